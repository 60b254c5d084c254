//! Units at the edges: scenes are in millimetres, the model in metres.

/// Millimetres to metres.
pub fn mm(v: f64) -> f64 {
    v * 1e-3
}
