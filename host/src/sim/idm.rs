//! The Intelligent Driver Model (Treiber et al. 2000), used by the traffic and by the expert.

/// IDM parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdmParams {
    /// Maximum acceleration a, m/s^2.
    pub accel: f64,
    /// Comfortable deceleration b, m/s^2.
    pub decel: f64,
    /// Minimum gap at standstill s0, metres.
    pub min_gap: f64,
    /// Time headway T, seconds.
    pub headway: f64,
    /// Acceleration exponent delta.
    pub delta: f64,
}

/// The IDM acceleration for speed `v`, desired speed `v0`, and an optional leader at gap
/// `gap` (metres) moving at `v_lead`.
pub fn idm_accel(p: &IdmParams, v: f64, v0: f64, leader: Option<(f64, f64)>) -> f64 {
    let free = if v0 > 1e-6 {
        1.0 - (v / v0).powf(p.delta)
    } else {
        -1.0
    };
    let interaction = match leader {
        Some((gap, v_lead)) => {
            let s_star = p.min_gap
                + (v * p.headway + v * (v - v_lead) / (2.0 * (p.accel * p.decel).sqrt())).max(0.0);
            let s = gap.max(0.1);
            (s_star / s).powi(2)
        }
        None => 0.0,
    };
    p.accel * (free - interaction)
}

/// PDM-Lite's IDM target speed: the state `[x, v]` integrated over one tick `dt` with the
/// leader moving at constant speed, returning the speed at the end, clipped at zero. A
/// fixed-step RK4 replaces scipy's adaptive RK45 (the same ODE over 0.05 s).
pub fn idm_target_speed(p: &IdmParams, v: f64, v0: f64, gap0: f64, v_lead: f64, dt: f64) -> f64 {
    let f = |x: f64, v: f64, t: f64| -> f64 {
        let gap = gap0 + t * v_lead - x;
        idm_accel(p, v.max(0.0), v0, Some((gap, v_lead)))
    };
    let (mut x, mut vv) = (0.0f64, v);
    let steps = 4;
    let h = dt / steps as f64;
    for k in 0..steps {
        let t = k as f64 * h;
        let k1v = f(x, vv, t);
        let k1x = vv;
        let k2v = f(x + 0.5 * h * k1x, vv + 0.5 * h * k1v, t + 0.5 * h);
        let k2x = vv + 0.5 * h * k1v;
        let k3v = f(x + 0.5 * h * k2x, vv + 0.5 * h * k2v, t + 0.5 * h);
        let k3x = vv + 0.5 * h * k2v;
        let k4v = f(x + h * k3x, vv + h * k3v, t + h);
        let k4x = vv + h * k3v;
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        vv += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    vv.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: IdmParams = IdmParams {
        accel: 24.0,
        decel: 3.72,
        min_gap: 6.0,
        headway: 0.1,
        delta: 4.0,
    };

    #[test]
    fn free_road_accelerates_and_obstacle_brakes() {
        assert!(idm_accel(&P, 5.0, 10.0, None) > 0.0);
        assert!(idm_accel(&P, 10.0, 10.0, None).abs() < 1e-9);
        assert!(idm_accel(&P, 10.0, 10.0, Some((10.0, 0.0))) < -5.0);
        // Standing at the minimum gap is an equilibrium.
        assert!(idm_accel(&P, 0.0, 10.0, Some((6.0, 0.0))).abs() < 1e-9);
        let t = idm_target_speed(&P, 10.0, 10.0, 15.0, 0.0, 0.05);
        assert!(t < 10.0 && t > 9.0, "{t}");
        assert_eq!(idm_target_speed(&P, 0.0, 10.0, 3.0, 0.0, 0.05), 0.0);
    }
}
