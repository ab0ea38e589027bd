//! Dormand–Prince 8(5,3) ("DOP853", Hairer, Nørsett & Wanner, *Solving
//! Ordinary Differential Equations I*, §II.10) for small autonomous systems
//! `y' = f(y)` with a fixed-size state.
//!
//! Adaptive step with the mixed rtol/atol error control of the original code,
//! a 7th-order dense output over the last accepted step, and an exact
//! single step of any size from the start of the last step (used to land on
//! an event time). The coefficients are Hairer's.

#![allow(clippy::excessive_precision)] // Hairer's coefficients, as published.

use nalgebra::SVector;

/// Local error tolerances: the solver keeps the local error estimate of each
/// component below `atol + rtol * |y|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    pub rtol: f64,
    pub atol: f64,
}

const N_STAGES: usize = 12;
const N_STAGES_EXTENDED: usize = 16;
const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// `-1 / (error estimator order + 1)`.
const ERROR_EXPONENT: f64 = -1.0 / 8.0;

const A: [[f64; N_STAGES_EXTENDED]; N_STAGES_EXTENDED] = {
    let mut a = [[0.0; N_STAGES_EXTENDED]; N_STAGES_EXTENDED];
    a[1][0] = 5.26001519587677318785587544488e-2;

    a[2][0] = 1.97250569845378994544595329183e-2;
    a[2][1] = 5.91751709536136983633785987549e-2;

    a[3][0] = 2.95875854768068491816892993775e-2;
    a[3][2] = 8.87627564304205475450678981324e-2;

    a[4][0] = 2.41365134159266685502369798665e-1;
    a[4][2] = -8.84549479328286085344864962717e-1;
    a[4][3] = 9.24834003261792003115737966543e-1;

    a[5][0] = 3.7037037037037037037037037037e-2;
    a[5][3] = 1.70828608729473871279604482173e-1;
    a[5][4] = 1.25467687566822425016691814123e-1;

    a[6][0] = 3.7109375e-2;
    a[6][3] = 1.70252211019544039314978060272e-1;
    a[6][4] = 6.02165389804559606850219397283e-2;
    a[6][5] = -1.7578125e-2;

    a[7][0] = 3.70920001185047927108779319836e-2;
    a[7][3] = 1.70383925712239993810214054705e-1;
    a[7][4] = 1.07262030446373284651809199168e-1;
    a[7][5] = -1.53194377486244017527936158236e-2;
    a[7][6] = 8.27378916381402288758473766002e-3;

    a[8][0] = 6.24110958716075717114429577812e-1;
    a[8][3] = -3.36089262944694129406857109825;
    a[8][4] = -8.68219346841726006818189891453e-1;
    a[8][5] = 2.75920996994467083049415600797e1;
    a[8][6] = 2.01540675504778934086186788979e1;
    a[8][7] = -4.34898841810699588477366255144e1;

    a[9][0] = 4.77662536438264365890433908527e-1;
    a[9][3] = -2.48811461997166764192642586468;
    a[9][4] = -5.90290826836842996371446475743e-1;
    a[9][5] = 2.12300514481811942347288949897e1;
    a[9][6] = 1.52792336328824235832596922938e1;
    a[9][7] = -3.32882109689848629194453265587e1;
    a[9][8] = -2.03312017085086261358222928593e-2;

    a[10][0] = -9.3714243008598732571704021658e-1;
    a[10][3] = 5.18637242884406370830023853209;
    a[10][4] = 1.09143734899672957818500254654;
    a[10][5] = -8.14978701074692612513997267357;
    a[10][6] = -1.85200656599969598641566180701e1;
    a[10][7] = 2.27394870993505042818970056734e1;
    a[10][8] = 2.49360555267965238987089396762;
    a[10][9] = -3.0467644718982195003823669022;

    a[11][0] = 2.27331014751653820792359768449;
    a[11][3] = -1.05344954667372501984066689879e1;
    a[11][4] = -2.00087205822486249909675718444;
    a[11][5] = -1.79589318631187989172765950534e1;
    a[11][6] = 2.79488845294199600508499808837e1;
    a[11][7] = -2.85899827713502369474065508674;
    a[11][8] = -8.87285693353062954433549289258;
    a[11][9] = 1.23605671757943030647266201528e1;
    a[11][10] = 6.43392746015763530355970484046e-1;

    // Row 12 holds the weights B of the 8th-order solution.
    a[12][0] = 5.42937341165687622380535766363e-2;
    a[12][5] = 4.45031289275240888144113950566;
    a[12][6] = 1.89151789931450038304281599044;
    a[12][7] = -5.8012039600105847814672114227;
    a[12][8] = 3.1116436695781989440891606237e-1;
    a[12][9] = -1.52160949662516078556178806805e-1;
    a[12][10] = 2.01365400804030348374776537501e-1;
    a[12][11] = 4.47106157277725905176885569043e-2;

    // Rows 13..16: the extra stages of the dense output.
    a[13][0] = 5.61675022830479523392909219681e-2;
    a[13][6] = 2.53500210216624811088794765333e-1;
    a[13][7] = -2.46239037470802489917441475441e-1;
    a[13][8] = -1.24191423263816360469010140626e-1;
    a[13][9] = 1.5329179827876569731206322685e-1;
    a[13][10] = 8.20105229563468988491666602057e-3;
    a[13][11] = 7.56789766054569976138603589584e-3;
    a[13][12] = -8.298e-3;

    a[14][0] = 3.18346481635021405060768473261e-2;
    a[14][5] = 2.83009096723667755288322961402e-2;
    a[14][6] = 5.35419883074385676223797384372e-2;
    a[14][7] = -5.49237485713909884646569340306e-2;
    a[14][10] = -1.08347328697249322858509316994e-4;
    a[14][11] = 3.82571090835658412954920192323e-4;
    a[14][12] = -3.40465008687404560802977114492e-4;
    a[14][13] = 1.41312443674632500278074618366e-1;

    a[15][0] = -4.28896301583791923408573538692e-1;
    a[15][5] = -4.69762141536116384314449447206;
    a[15][6] = 7.68342119606259904184240953878;
    a[15][7] = 4.06898981839711007970213554331;
    a[15][8] = 3.56727187455281109270669543021e-1;
    a[15][12] = -1.39902416515901462129418009734e-3;
    a[15][13] = 2.9475147891527723389556272149;
    a[15][14] = -9.15095847217987001081870187138;
    a
};

const B: [f64; N_STAGES_EXTENDED] = A[N_STAGES];

/// Weights of the 3rd-order error estimate (over stages 0..=12).
const E3: [f64; N_STAGES + 1] = {
    let mut e = [0.0; N_STAGES + 1];
    let mut i = 0;
    while i < N_STAGES {
        e[i] = B[i];
        i += 1;
    }
    e[0] -= 0.244094488188976377952755905512;
    e[8] -= 0.733846688281611857341361741547;
    e[11] -= 0.220588235294117647058823529412e-1;
    e
};

/// Weights of the 5th-order error estimate (over stages 0..=12).
const E5: [f64; N_STAGES + 1] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e+1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e+1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
    0.0,
];

/// Coefficients of the upper four terms of the dense output polynomial.
const D: [[f64; N_STAGES_EXTENDED]; 4] = {
    let mut d = [[0.0; N_STAGES_EXTENDED]; 4];
    d[0][0] = -0.84289382761090128651353491142e+1;
    d[0][5] = 0.56671495351937776962531783590;
    d[0][6] = -0.30689499459498916912797304727e+1;
    d[0][7] = 0.23846676565120698287728149680e+1;
    d[0][8] = 0.21170345824450282767155149946e+1;
    d[0][9] = -0.87139158377797299206789907490;
    d[0][10] = 0.22404374302607882758541771650e+1;
    d[0][11] = 0.63157877876946881815570249290;
    d[0][12] = -0.88990336451333310820698117400e-1;
    d[0][13] = 0.18148505520854727256656404962e+2;
    d[0][14] = -0.91946323924783554000451984436e+1;
    d[0][15] = -0.44360363875948939664310572000e+1;

    d[1][0] = 0.10427508642579134603413151009e+2;
    d[1][5] = 0.24228349177525818288430175319e+3;
    d[1][6] = 0.16520045171727028198505394887e+3;
    d[1][7] = -0.37454675472269020279518312152e+3;
    d[1][8] = -0.22113666853125306036270938578e+2;
    d[1][9] = 0.77334326684722638389603898808e+1;
    d[1][10] = -0.30674084731089398182061213626e+2;
    d[1][11] = -0.93321305264302278729567221706e+1;
    d[1][12] = 0.15697238121770843886131091075e+2;
    d[1][13] = -0.31139403219565177677282850411e+2;
    d[1][14] = -0.93529243588444783865713862664e+1;
    d[1][15] = 0.35816841486394083752465898540e+2;

    d[2][0] = 0.19985053242002433820987653617e+2;
    d[2][5] = -0.38703730874935176555105901742e+3;
    d[2][6] = -0.18917813819516756882830838328e+3;
    d[2][7] = 0.52780815920542364900561016686e+3;
    d[2][8] = -0.11573902539959630126141871134e+2;
    d[2][9] = 0.68812326946963000169666922661e+1;
    d[2][10] = -0.10006050966910838403183860980e+1;
    d[2][11] = 0.77771377980534432092869265740;
    d[2][12] = -0.27782057523535084065932004339e+1;
    d[2][13] = -0.60196695231264120758267380846e+2;
    d[2][14] = 0.84320405506677161018159903784e+2;
    d[2][15] = 0.11992291136182789328035130030e+2;

    d[3][0] = -0.25693933462703749003312586129e+2;
    d[3][5] = -0.15418974869023643374053993627e+3;
    d[3][6] = -0.23152937917604549567536039109e+3;
    d[3][7] = 0.35763911791061412378285349910e+3;
    d[3][8] = 0.93405324183624310003907691704e+2;
    d[3][9] = -0.37458323136451633156875139351e+2;
    d[3][10] = 0.10409964950896230045147246184e+3;
    d[3][11] = 0.29840293426660503123344363579e+2;
    d[3][12] = -0.43533456590011143754432175058e+2;
    d[3][13] = 0.96324553959188282948394950600e+2;
    d[3][14] = -0.39177261675615439165231486172e+2;
    d[3][15] = -0.14972683625798562581422125276e+3;
    d
};

/// Why the integrator stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepError {
    /// The step size fell below the floating-point resolution of `t`
    /// (the right-hand side is singular or returns non-finite values).
    StepTooSmall,
}

/// The 7th-order interpolant over one accepted step `[t_old, t_old + h]`.
#[derive(Debug, Clone)]
pub struct DenseStep<const N: usize> {
    t_old: f64,
    h: f64,
    y_old: SVector<f64, N>,
    coefficients: [SVector<f64, N>; 7],
}

impl<const N: usize> DenseStep<N> {
    /// The interpolated state at time `t` (meant for `t` inside the step).
    pub fn eval(&self, t: f64) -> SVector<f64, N> {
        let x = (t - self.t_old) / self.h;
        let mut y = SVector::<f64, N>::zeros();
        for (i, c) in self.coefficients.iter().rev().enumerate() {
            y += c;
            y *= if i % 2 == 0 { x } else { 1.0 - x };
        }
        y + self.y_old
    }
}

/// An adaptive DOP853 integrator of `y' = rhs(y)` from `t = 0`.
pub struct Dop853<F, const N: usize>
where
    F: Fn(&SVector<f64, N>) -> SVector<f64, N>,
{
    rhs: F,
    tolerances: Tolerances,
    max_step: f64,
    h_abs: f64,
    /// Time and state at the end of the last accepted step.
    pub t: f64,
    pub y: SVector<f64, N>,
    f: SVector<f64, N>,
    /// Time and state at the start of the last accepted step.
    pub t_old: f64,
    pub y_old: SVector<f64, N>,
    f_old: SVector<f64, N>,
    k: [SVector<f64, N>; N_STAGES_EXTENDED],
}

fn rms<const N: usize>(v: &SVector<f64, N>) -> f64 {
    (v.norm_squared() / N as f64).sqrt()
}

impl<F, const N: usize> Dop853<F, N>
where
    F: Fn(&SVector<f64, N>) -> SVector<f64, N>,
{
    /// A solver at `t = 0`, `y = y0`, whose steps never exceed `max_step`.
    pub fn new(rhs: F, y0: SVector<f64, N>, tolerances: Tolerances, max_step: f64) -> Self {
        let f0 = rhs(&y0);
        let mut solver = Self {
            rhs,
            tolerances,
            max_step,
            h_abs: 0.0,
            t: 0.0,
            y: y0,
            f: f0,
            t_old: 0.0,
            y_old: y0,
            f_old: f0,
            k: [SVector::zeros(); N_STAGES_EXTENDED],
        };
        solver.h_abs = solver.initial_step();
        solver
    }

    /// Hairer's starting step heuristic (§II.4).
    fn initial_step(&self) -> f64 {
        let Tolerances { rtol, atol } = self.tolerances;
        let scale = self.y.map(|v| atol + v.abs() * rtol);
        let d0 = rms(&self.y.component_div(&scale));
        let d1 = rms(&self.f.component_div(&scale));
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let y1 = self.y + self.f * h0;
        let f1 = (self.rhs)(&y1);
        let d2 = rms(&(f1 - self.f).component_div(&scale)) / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 8.0)
        };
        (100.0 * h0).min(h1).min(self.max_step)
    }

    /// Stages 1..12 from `(y, f)` with step `h`; returns the 8th-order
    /// solution and stores the stages in `k` (`k[12]` is `rhs(y_new)`).
    fn rk_stages(
        rhs: &F,
        y: &SVector<f64, N>,
        f: &SVector<f64, N>,
        h: f64,
        k: &mut [SVector<f64, N>; N_STAGES_EXTENDED],
    ) -> SVector<f64, N> {
        k[0] = *f;
        for s in 1..N_STAGES {
            let dy = combine(&A[s][..s], &k[..s]) * h;
            k[s] = rhs(&(y + dy));
        }
        let y_new = y + combine(&B[..N_STAGES], &k[..N_STAGES]) * h;
        k[N_STAGES] = rhs(&y_new);
        y_new
    }

    /// Takes one accepted step, shrinking the step size until the error
    /// estimate is within tolerance.
    pub fn step(&mut self) -> Result<(), StepError> {
        let Tolerances { rtol, atol } = self.tolerances;
        let min_step = 10.0 * (self.t.next_up() - self.t);
        let mut h = self.h_abs.min(self.max_step);
        let mut rejected = false;
        loop {
            if h < min_step {
                return Err(StepError::StepTooSmall);
            }
            let y_new = Self::rk_stages(&self.rhs, &self.y, &self.f, h, &mut self.k);
            let error = if y_new.iter().all(|v| v.is_finite()) {
                let scale = self
                    .y
                    .zip_map(&y_new, |a, b| atol + a.abs().max(b.abs()) * rtol);
                let err5 = combine(&E5, &self.k[..=N_STAGES]).component_div(&scale);
                let err3 = combine(&E3, &self.k[..=N_STAGES]).component_div(&scale);
                let (e5, e3) = (err5.norm_squared(), err3.norm_squared());
                if e5 == 0.0 && e3 == 0.0 {
                    0.0
                } else {
                    h * e5 / ((e5 + 0.01 * e3) * N as f64).sqrt()
                }
            } else {
                f64::INFINITY
            };
            if error < 1.0 {
                let mut factor = if error == 0.0 {
                    MAX_FACTOR
                } else {
                    MAX_FACTOR.min(SAFETY * error.powf(ERROR_EXPONENT))
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                self.t_old = self.t;
                self.y_old = self.y;
                self.f_old = self.f;
                self.t += h;
                self.y = y_new;
                self.f = self.k[N_STAGES];
                self.h_abs = h * factor;
                return Ok(());
            }
            let shrink = if error.is_finite() {
                MIN_FACTOR.max(SAFETY * error.powf(ERROR_EXPONENT))
            } else {
                MIN_FACTOR
            };
            h *= shrink;
            rejected = true;
        }
    }

    /// The dense output over the last accepted step (three extra stages).
    pub fn dense(&mut self) -> DenseStep<N> {
        let h = self.t - self.t_old;
        for s in N_STAGES + 1..N_STAGES_EXTENDED {
            let dy = combine(&A[s][..s], &self.k[..s]) * h;
            self.k[s] = (self.rhs)(&(self.y_old + dy));
        }
        let delta = self.y - self.y_old;
        let mut coefficients = [SVector::zeros(); 7];
        coefficients[0] = delta;
        coefficients[1] = self.f_old * h - delta;
        coefficients[2] = delta * 2.0 - (self.f + self.f_old) * h;
        for (i, d) in D.iter().enumerate() {
            coefficients[3 + i] = combine(d, &self.k) * h;
        }
        DenseStep {
            t_old: self.t_old,
            h,
            y_old: self.y_old,
            coefficients,
        }
    }

    /// The 8th-order solution of one step of size `h` from the start of the
    /// last accepted step, i.e. the state at `t_old + h`.
    pub fn step_from_old(&self, h: f64) -> SVector<f64, N> {
        let mut k = [SVector::zeros(); N_STAGES_EXTENDED];
        Self::rk_stages(&self.rhs, &self.y_old, &self.f_old, h, &mut k)
    }
}

/// `sum_i weights[i] * vectors[i]`.
fn combine<const N: usize>(weights: &[f64], vectors: &[SVector<f64, N>]) -> SVector<f64, N> {
    weights
        .iter()
        .zip(vectors)
        .fold(SVector::zeros(), |acc, (w, v)| acc + v * *w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn oscillator(y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], -y[0])
    }

    #[test]
    fn harmonic_oscillator_matches_closed_form() {
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
        };
        let mut solver = Dop853::new(oscillator, Vector2::new(1.0, 0.0), tol, 0.5);
        while solver.t < 10.0 {
            solver.step().unwrap();
            let (c, s) = (solver.t.cos(), solver.t.sin());
            assert!(
                (solver.y[0] - c).abs() < 1e-10,
                "t={} y={}",
                solver.t,
                solver.y
            );
            assert!((solver.y[1] + s).abs() < 1e-10);
        }
    }

    #[test]
    fn dense_output_interpolates_to_high_order() {
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
        };
        let mut solver = Dop853::new(oscillator, Vector2::new(1.0, 0.0), tol, 0.5);
        for _ in 0..5 {
            solver.step().unwrap();
            let dense = solver.dense();
            for j in 0..=10 {
                let t = solver.t_old + (solver.t - solver.t_old) * j as f64 / 10.0;
                assert!((dense.eval(t)[0] - t.cos()).abs() < 1e-10, "t={t}");
                let exact = solver.step_from_old(t - solver.t_old);
                assert!((exact[0] - t.cos()).abs() < 1e-11, "t={t}");
            }
        }
    }
}
