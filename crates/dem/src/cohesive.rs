//! A cohesive bond in mixed mode: normal and shear share one damage variable, driven by an
//! effective opening; once failed the bond is a frictional contact.
//!
//! With kn, ks the bond springs and δn, δs its normal and shear relative displacements, the
//! effective opening is δe = √(⟨δn⟩₊² + (ks/kn)·δs²), so that the elastic energy
//! ½kn⟨δn⟩₊² + ½ks δs² equals ½kn δe². The normal law F(δe) of [`CohesiveLaw`] (stiffness kn,
//! strength S, work W) sets the secant ratio s = F(δmax)/(kn δmax) at the largest δe reached;
//! then Fn = s·kn·δn in tension (kn·δn in compression) and Fs = s·ks·δs. Because both forces
//! are s times the gradient of ½kn δe², a bond that fails dissipates exactly W whatever the
//! mix of opening and sliding, and in pure opening it is the normal law itself. A failed
//! bond carries nothing in tension; closed in compression it is a [`FrictionalContact`].

use crate::bond_law::{BondState, CohesiveLaw};
use crate::contact::{ContactState, FrictionalContact, Response};

/// A mixed-mode cohesive bond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CohesiveBond {
    /// The envelope in effective opening (stiffness kn).
    pub law: CohesiveLaw,
    /// Shear stiffness ks (N/m).
    pub ks_n_per_m: f64,
    /// Friction coefficient once failed (–).
    pub friction: f64,
}

/// History of a cohesive bond.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CohesiveState {
    /// Largest effective opening reached.
    pub damage: BondState,
    /// Crack-face contact, used once the bond has failed.
    pub contact: ContactState,
    /// Share of the sliding term (ks/kn)·δs² in δe² when the bond failed: 0 pure opening,
    /// 1 pure sliding (tension or shear mode).
    pub shear_share_at_failure: f64,
}

impl CohesiveBond {
    #[inline]
    fn kn(&self) -> f64 {
        self.law.stiffness_n_per_m()
    }

    /// Effective opening δe (m).
    #[inline]
    pub fn effective_opening_m(&self, normal_m: f64, shear_m: f64) -> f64 {
        let t = normal_m.max(0.0);
        (t * t + self.ks_n_per_m / self.kn() * shear_m * shear_m).sqrt()
    }

    #[inline]
    fn face_contact(&self) -> FrictionalContact {
        FrictionalContact {
            kn_n_per_m: self.kn(),
            ks_n_per_m: self.ks_n_per_m,
            friction: self.friction,
            gap_m: 0.0,
        }
    }

    /// True once the bond has failed.
    pub fn is_failed(&self, state: &CohesiveState) -> bool {
        self.law.is_failed(state.damage)
    }

    /// Energy dissipated by damage (J).
    #[inline]
    pub fn dissipated_j(&self, state: &CohesiveState) -> f64 {
        self.law.dissipated_j(state.damage)
    }

    /// Response at (δn, δs) (m) and the state it would leave.
    #[inline]
    pub fn response(
        &self,
        normal_m: f64,
        shear_m: f64,
        state: CohesiveState,
    ) -> (Response, CohesiveState) {
        let kn = self.kn();
        let opening = self.effective_opening_m(normal_m, shear_m);
        let damage = BondState {
            max_opening_m: state.damage.max_opening_m.max(opening),
        };
        let mut next = CohesiveState { damage, ..state };
        if self.law.is_failed(damage) {
            if !self.law.is_failed(state.damage) && opening > 0.0 {
                let slide = self.ks_n_per_m / kn * shear_m * shear_m;
                next.shear_share_at_failure = (slide / (opening * opening)).min(1.0);
            }
            let (r, c) = self
                .face_contact()
                .response(normal_m, shear_m, state.contact);
            next.contact = c;
            return (r, next);
        }
        // Until failure the face contact only tracks the shear, so it starts stuck.
        next.contact.slip_m = shear_m;
        let s = self.law.secant_ratio(damage);
        let (normal_n, normal_k) = if normal_m >= 0.0 {
            (s * kn * normal_m, s * kn)
        } else {
            (kn * normal_m, kn)
        };
        let shear_n = s * self.ks_n_per_m * shear_m;
        let stored_j = 0.5 * (normal_n * normal_m + shear_n * shear_m);
        let r = Response {
            normal_n,
            shear_n,
            normal_stiffness_n_per_m: normal_k,
            shear_stiffness_n_per_m: s * self.ks_n_per_m,
            stored_j,
            tangent: self.tangent(normal_m, shear_m, opening, state.damage, s),
        };
        (r, next)
    }

    /// Consistent tangent of an unfailed bond at (δn, δs) with effective opening δe from the
    /// committed damage, at secant ratio s. Where damage grows (δe past the committed largest
    /// opening, or at it, and past δ₀), the forces s(δe)·kn·⟨δn⟩₊ and s(δe)·ks·δs vary with s too:
    /// since ∇δe = v/(kn·δe) with v = (kn·⟨δn⟩₊, ks·δs), the tangent is
    /// diag(s·kn or kn, s·ks) + s′(δe)/(kn·δe)·v·vᵀ, symmetric. Elsewhere (unloading,
    /// reloading below the largest opening) the secant is fixed.
    fn tangent(
        &self,
        normal_m: f64,
        shear_m: f64,
        opening_m: f64,
        committed: BondState,
        s: f64,
    ) -> [[f64; 2]; 2] {
        let kn = self.kn();
        let ks = self.ks_n_per_m;
        let normal_k = if normal_m >= 0.0 { s * kn } else { kn };
        let mut t = [[normal_k, 0.0], [0.0, s * ks]];
        if opening_m >= committed.max_opening_m && opening_m > 0.0 {
            let c = self.law.secant_ratio_slope_per_m(opening_m) / (kn * opening_m);
            let v = [kn * normal_m.max(0.0), ks * shear_m];
            for (a, row) in t.iter_mut().enumerate() {
                for (b, x) in row.iter_mut().enumerate() {
                    *x += c * v[a] * v[b];
                }
            }
        }
        t
    }
}
