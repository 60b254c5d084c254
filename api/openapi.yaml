openapi: 3.1.0
info:
  title: fracfit
  version: 0.1.0
  description: >
    Calibrates bonded-particle fracture models of asphalt concrete against lab force–CMOD
    curves. Units are in the field names (cmod_mm, force_n, strength_mpa, fracture_energy_j_m2,
    youngs_modulus_gpa); times are RFC 3339 UTC. Errors are RFC 9457 problem+json with
    field-level detail. Writes need `Authorization: Bearer TOKEN` (`fracfit token create`);
    reads are open unless the server runs with --private-reads.
servers:
  - url: http://localhost:8080
security:
  - bearer: []
paths:
  /v1/experiments:
    post:
      summary: Upload a measured force–CMOD curve
      description: >
        CSV as lab machines write it (comma, semicolon or tab; decimal comma; preamble lines;
        headers such as `CMOD (mm)`, `Force (kN)`, `Load [N]`), as the body (`text/csv`) or
        the `file` field of a multipart form, or JSON `{cmod_mm, force_n}`. The same bytes
        uploaded again return the stored experiment (200).
      parameters:
        - { name: name, in: query, schema: { type: string } }
        - { name: force_unit, in: query, schema: { type: string, enum: [N, kN] }, description: Force unit when the header does not state it }
        - { name: specimen, in: query, schema: { type: string, enum: [dct, seb] }, description: "The specimen the curve was measured on, when the file does not state it (a preamble line such as 'Specimen type: DC(T)', a JSON curve's specimen); a calibration refuses a curve whose scene is of another type" }
        - { name: column, in: query, schema: { type: string }, description: "Force column: auto, mean, or a header name" }
        - { name: filter, in: query, schema: { type: string, enum: [auto, none] }, description: "auto (default): a pre-load hold merged, the ripple of a dense record averaged over ±0.25 % of the CMOD at the peak and the record thinned to at most 2000 points; none: every row as read" }
      requestBody:
        required: true
        content:
          text/csv: { schema: { type: string } }
          application/json: { schema: { $ref: '#/components/schemas/CurveJson' } }
          multipart/form-data:
            schema: { type: object, properties: { file: { type: string, format: binary } } }
      responses:
        '201': { description: Stored, headers: { Location: { schema: { type: string } } }, content: { application/json: { schema: { $ref: '#/components/schemas/Experiment' } } } }
        '200': { description: Already stored (same content hash), content: { application/json: { schema: { $ref: '#/components/schemas/Experiment' } } } }
        '401': { $ref: '#/components/responses/Problem' }
        '413': { $ref: '#/components/responses/Problem' }
        '415': { $ref: '#/components/responses/Problem' }
        '422': { $ref: '#/components/responses/Problem' }
    get:
      summary: List experiments, newest first
      parameters:
        - $ref: '#/components/parameters/PageSize'
        - $ref: '#/components/parameters/PageToken'
      responses:
        '200': { description: A page, content: { application/json: { schema: { type: object, properties: { items: { type: array, items: { $ref: '#/components/schemas/Experiment' } }, next_page_token: { type: [string, 'null'] } } } } } }
        '400': { $ref: '#/components/responses/Problem' }
        '422': { $ref: '#/components/responses/Problem' }
  /v1/experiments/{id}:
    get:
      summary: One experiment with its cleaned curve
      parameters: [ { $ref: '#/components/parameters/Id' } ]
      responses:
        '200': { description: The experiment, content: { application/json: { schema: { $ref: '#/components/schemas/Experiment' } } } }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/calibrations:
    post:
      summary: Queue a calibration
      parameters: [ { $ref: '#/components/parameters/IdempotencyKey' } ]
      requestBody:
        required: true
        content: { application/json: { schema: { $ref: '#/components/schemas/CalibrationRequest' } } }
      responses:
        '202': { description: Queued, headers: { Location: { schema: { type: string } } }, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '401': { $ref: '#/components/responses/Problem' }
        '409': { $ref: '#/components/responses/Problem' }
        '413': { $ref: '#/components/responses/Problem' }
        '415': { $ref: '#/components/responses/Problem' }
        '422': { $ref: '#/components/responses/Problem' }
        '503': { $ref: '#/components/responses/Problem' }
  /v1/calibrations/{id}:
    get:
      summary: A calibration's state, progress and, when done, its result
      parameters: [ { $ref: '#/components/parameters/Id' } ]
      responses:
        '200': { description: The job, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/calibrations/{id}/events:
    get:
      summary: Server-sent events, one `progress` per optimiser iteration (its `id` the event's id), then `end`
      description: >-
        Events are read from the store, so any API process streams what any worker wrote. A
        reconnecting client sends `Last-Event-ID` (browsers' EventSource does so itself) and
        gets only the events after it.
      parameters:
        - { $ref: '#/components/parameters/Id' }
        - { name: Last-Event-ID, in: header, required: false, description: The id of the last event received, schema: { type: integer, minimum: 0 } }
      responses:
        '200': { description: An event stream, content: { text/event-stream: { schema: { type: string } } } }
        '400': { $ref: '#/components/responses/Problem' }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/calibrations/{id}/cancel:
    post:
      summary: Cancel (a queued job at once, a running one at its next forward run)
      parameters: [ { $ref: '#/components/parameters/Id' } ]
      responses:
        '202': { description: Cancelled or flagged, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/simulations:
    post:
      summary: Queue a forward run of a scene
      parameters: [ { $ref: '#/components/parameters/IdempotencyKey' } ]
      requestBody:
        required: true
        content: { application/json: { schema: { $ref: '#/components/schemas/SimulationRequest' } } }
      responses:
        '202': { description: Queued, headers: { Location: { schema: { type: string } } }, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '401': { $ref: '#/components/responses/Problem' }
        '413': { $ref: '#/components/responses/Problem' }
        '415': { $ref: '#/components/responses/Problem' }
        '422': { $ref: '#/components/responses/Problem' }
        '503': { $ref: '#/components/responses/Problem' }
  /v1/simulations/{id}:
    get:
      summary: A simulation's state and, when done, its summary with the curves
      parameters: [ { $ref: '#/components/parameters/Id' } ]
      responses:
        '200': { description: The job, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/simulations/{id}/cancel:
    post:
      summary: Cancel a queued simulation (a running one finishes; forward runs take seconds)
      parameters: [ { $ref: '#/components/parameters/Id' } ]
      responses:
        '202': { description: Cancelled or flagged, content: { application/json: { schema: { $ref: '#/components/schemas/Job' } } } }
        '404': { $ref: '#/components/responses/Problem' }
  /v1/jobs:
    get:
      summary: Run history, newest first, with counts per state
      parameters:
        - { name: state, in: query, schema: { type: string, enum: [queued, running, succeeded, failed, cancelled] } }
        - { name: kind, in: query, schema: { type: string, enum: [calibration, simulation] } }
        - $ref: '#/components/parameters/PageSize'
        - $ref: '#/components/parameters/PageToken'
      responses:
        '200': { description: A page, content: { application/json: { schema: { type: object, properties: { items: { type: array, items: { $ref: '#/components/schemas/Job' } }, next_page_token: { type: [string, 'null'] }, counts: { type: object, additionalProperties: { type: integer } } } } } } }
        '422': { $ref: '#/components/responses/Problem' }
  /v1/openapi.json:
    get:
      summary: This document as JSON
      security: []
      responses:
        '200': { description: OpenAPI 3.1, content: { application/json: { schema: { type: object } } } }
  /healthz:
    get:
      summary: Health (the database answers)
      security: []
      responses:
        '200': { description: Healthy, content: { application/json: { schema: { type: object, properties: { status: { type: string }, workers: { type: integer }, busy: { type: integer } } } } } }
        '503': { $ref: '#/components/responses/Problem' }
  /metrics:
    get:
      summary: Prometheus metrics (jobs by state, queue depth, busy workers, job durations)
      security: []
      responses:
        '200': { description: Prometheus text format, content: { text/plain: { schema: { type: string } } } }
  /:
    get:
      summary: The dashboard (HTML)
      security: []
      responses:
        '200': { description: The page, content: { text/html: { schema: { type: string } } } }
components:
  securitySchemes:
    bearer: { type: http, scheme: bearer, description: "A token from `fracfit token create --name NAME`; required for writes, and for reads with --private-reads" }
  parameters:
    Id: { name: id, in: path, required: true, schema: { type: integer } }
    PageSize: { name: page_size, in: query, schema: { type: integer, minimum: 1, maximum: 200, default: 20 } }
    PageToken: { name: page_token, in: query, schema: { type: string }, description: next_page_token of the previous page }
    IdempotencyKey: { name: Idempotency-Key, in: header, schema: { type: string, maxLength: 200 }, description: The same key returns the job first queued with it }
  responses:
    Problem:
      description: RFC 9457 problem details
      content: { application/problem+json: { schema: { $ref: '#/components/schemas/Problem' } } }
  schemas:
    Problem:
      type: object
      required: [type, title, status, detail]
      properties:
        type: { type: string }
        title: { type: string }
        status: { type: integer }
        detail: { type: string }
        errors:
          type: array
          items: { type: object, required: [field, message], properties: { field: { type: string }, line: { type: integer }, message: { type: string } } }
    CurveJson:
      type: object
      required: [cmod_mm]
      properties:
        cmod_mm: { type: array, items: { type: number } }
        force_n: { type: array, items: { type: number } }
        force_kn: { type: array, items: { type: number } }
    Experiment:
      type: object
      properties:
        id: { type: integer }
        name: { type: string }
        created_at: { type: string, format: date-time }
        content_hash: { type: string, description: sha256 of the upload }
        content_type: { type: string }
        summary: { type: object, description: "curve: points, peak_force_n, cmod_at_peak_mm, final_cmod_mm, …; source: delimiter, decimal comma, units found, sign flipped, seating load removed" }
        curve: { type: object, description: "The cleaned curve: cmod_mm[], force_n[], source (GET by id only)" }
    SceneRef:
      description: A scene object (see the README's scene fields) or a bundled example's name
      oneOf:
        - { type: string, enum: [dct_homogeneous, seb_gregoire2013, seb_asphalt, dct_heterogeneous_case1, dct_heterogeneous_case2, dct_heterogeneous_case3, dct_viscoelastic] }
        - { type: object }
    CalibrationRequest:
      type: object
      description: "Give experiment_id (one curve) or experiment_ids (replicate specimens of the scene: one joint fit, each curve's own fit, the spread and the outliers), not both; other_specimens adds specimens of other scenes"
      required: [scene]
      additionalProperties: false
      properties:
        experiment_id: { type: [integer, 'null'], description: "The measured curve" }
        experiment_ids: { type: array, items: { type: integer }, maxItems: 16, uniqueItems: true, default: [], description: "Replicate curves, fitted jointly and each alone" }
        scene: { $ref: '#/components/schemas/SceneRef' }
        set: { type: array, items: { type: string }, default: [], description: "Scene overrides, dotted.path=value" }
        fit: { type: array, items: { type: string, enum: [auto, strength, fracture_energy, youngs_modulus, softening_shape, relaxation_time_scale, aggregate.strength, aggregate.fracture_energy, aggregate.youngs_modulus, mastic.strength, mastic.fracture_energy, mastic.youngs_modulus, interface.strength, interface.fracture_energy, interface.youngs_modulus] }, default: [auto], description: "[auto] (alone): E from the record's initial slope and the softening law (linear, bilinear with its kink free, exponential) chosen by BIC, each candidate fitting strength, fracture energy and E; the result's selection and modulus say what was done (a fit of several scenes, a microstructure or a viscoelastic bulk fits strength and fracture energy instead, with a warning). Or global values (in a heterogeneous scene a scale on all phases, keeping their ratios; relaxation_time_scale: a factor on a viscoelastic bulk's relaxation times), or one phase's own (phase.quantity, heterogeneous scenes only; not with the global of the same quantity)" }
        optimizer: { type: string, enum: [lm, nelder_mead], default: lm, description: "Levenberg–Marquardt or the Nelder–Mead simplex" }
        solver: { type: string, enum: [lm, nelder_mead, nelder-mead], deprecated: true, description: "The old name of optimizer (the scene's solver block is the DEM's): read, and the result warns; with optimizer it must agree" }
        max_evals: { type: integer, minimum: 1, maximum: 10000, default: 150 }
        starts: { type: integer, minimum: 1, maximum: 64, default: 1 }
        seed: { type: integer, default: 0 }
        realisations: { type: integer, minimum: 1, maximum: 16, default: 1, description: "Microstructure realisations per forward run (a generated microstructure's seed, seed + 1, …, in parallel): their mean curve is fitted and the result's realisations gives the band of their spread" }
        time_budget_s: { type: number }
        points: { type: integer, minimum: 10, maximum: 2000, default: 100 }
        peak_weight: { type: number, default: 0 }
        gf_weight: { type: number, default: 0 }
        bounds: { type: object, default: {}, additionalProperties: { type: object, properties: { initial: { type: number }, lower: { type: number }, upper: { type: number } } } }
        other_specimens:
          type: array
          default: []
          description: "Further specimens of the same material (an SE(B) beside the DC(T)), each its own scene and curves; the fitted parameters are shared, each curve is compared with its own scene's run, and the result's specimens gives each scene's fitted curve. At most 16 curves in all."
          items: { $ref: '#/components/schemas/OtherSpecimen' }
        per_scene: { type: array, items: { type: string }, default: [], description: "With other_specimens: parameters of fit free in each scene, one value per scene in the result (strength_mpa@0 for the request's own scene, @1 for the first other specimen's, …); the others are shared" }
    OtherSpecimen:
      type: object
      required: [scene, experiment_ids]
      additionalProperties: false
      properties:
        scene: { $ref: '#/components/schemas/SceneRef' }
        set: { type: array, items: { type: string }, default: [], description: "Its own overrides, applied after the request's set" }
        experiment_ids: { type: array, items: { type: integer }, minItems: 1, uniqueItems: true, description: "Its measured curves" }
        name: { type: [string, 'null'], description: "What results call it (default: the example's name, or other_specimens[k])" }
    SimulationRequest:
      type: object
      required: [scene]
      additionalProperties: false
      properties:
        scene: { $ref: '#/components/schemas/SceneRef' }
        set: { type: array, items: { type: string }, default: [] }
    Job:
      type: object
      properties:
        id: { type: integer }
        kind: { type: string, enum: [calibration, simulation] }
        state: { type: string, enum: [queued, running, succeeded, failed, cancelled] }
        attempts: { type: integer, description: "Runs interrupted: its worker was killed or its machine lost, and its lease ran out" }
        worker: { type: [string, 'null'], description: "The worker that claimed it last (host:pid:thread)" }
        attempt_history:
          type: array
          description: "One job's page only: each claim by a worker, first first; outcome succeeded, failed, cancelled, requeued (graceful stop) or lease expired (its worker killed or lost), null while it runs"
          items:
            type: object
            properties:
              attempt: { type: integer }
              worker: { type: string }
              started_at: { type: string, format: date-time }
              ended_at: { type: [string, 'null'], format: date-time }
              outcome: { type: [string, 'null'] }
        created_at: { type: string, format: date-time }
        started_at: { type: [string, 'null'], format: date-time }
        finished_at: { type: [string, 'null'], format: date-time }
        duration_s: { type: [number, 'null'] }
        experiment_id: { type: [integer, 'null'] }
        cancel_requested: { type: boolean }
        progress: { type: [object, 'null'], description: "Calibration: start, iteration, evaluations, best_cost, best_parameters, elapsed_s, stage (fit: iteration counts the optimiser's iterations; profile: iteration counts the profile runs, profiled names the parameter), candidate (with fit auto: linear, bilinear or exponential), and replicate, 0-based, during a replicate's own fit. Simulation: step, fraction, cmod_mm, force_n" }
        result: { type: [object, 'null'], description: "Calibration: parameters {value, std_error, lower, upper}, correlation, rms_error_pct_of_peak, peak_force_error_pct, evaluations, wall_s, converged, warnings, curve_fit, curve_measured, identifiability {eigenvalues, eigenvectors, relative_std_error, profile {interval, relative_std_error, second_basin, runs}, equally_good_starts, identifiable}; with experiment_ids also replicates {curves [{index, label, parameters, rms_error_pct_of_peak, joint_rms_error_pct_of_peak, outlier, outlier_reasons, curve_measured, curve_fit}], spread {key: {mean, std_dev, cv_pct, min, max}}, outliers, outlier_rule}. Simulation: the forward-run summary (curve, energies, bonds_by_phase, phases for a heterogeneous scene, crack statistics: failed_by_phase, main crack length, tortuosity, branches, microcracks)" }
        error: { type: [string, 'null'] }
        spec: { type: object, description: The request as accepted }
        links: { type: object }
