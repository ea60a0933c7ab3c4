//! Bracketed one-dimensional root finding, allocation-free.
//!
//! Written here rather than taken from a crate because every call sits in the phase-grid and
//! inverse hot paths, must never leave its bracket (the count of stationary points depends on
//! it), and has an exact derivative to hand; argmin's executor allocates per solve.

/// Newton steps safeguarded by bisection on `[a, b]`, where `f(a)` and `f(b)` differ in sign.
/// `f` returns `(value, derivative)`. Returns the root to `x_tol` (absolute).
#[inline]
pub fn newton_bisect(mut f: impl FnMut(f64) -> (f64, f64), mut a: f64, mut b: f64, x_tol: f64) -> f64 {
    let (fa, _) = f(a);
    let (fb, _) = f(b);
    if fa == 0.0 {
        return a;
    }
    if fb == 0.0 {
        return b;
    }
    // orient so that f(lo) < 0 < f(hi)
    let (mut lo, mut hi) = if fa < 0.0 { (a, b) } else { (b, a) };
    let mut x = 0.5 * (a + b);
    for _ in 0..200 {
        let (fx, dfx) = f(x);
        if fx == 0.0 {
            return x;
        }
        if fx < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - fx / dfx;
        let (left, right) = if lo < hi { (lo, hi) } else { (hi, lo) };
        let next = if dfx != 0.0 && newton > left && newton < right { newton } else { 0.5 * (lo + hi) };
        if (next - x).abs() <= x_tol || (right - left) <= x_tol {
            return next;
        }
        x = next;
        a = left;
        b = right;
    }
    let _ = (a, b);
    x
}

/// Brent-Dekker root on `[a, b]` (sign change required), for functions without a derivative.
#[inline]
pub fn brent(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, x_tol: f64) -> f64 {
    let (mut a, mut b) = (a, b);
    let (mut fa, mut fb) = (f(a), f(b));
    if fa == 0.0 {
        return a;
    }
    if fb == 0.0 {
        return b;
    }
    if fa.abs() < fb.abs() {
        std::mem::swap(&mut a, &mut b);
        std::mem::swap(&mut fa, &mut fb);
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut bisected = true;
    for _ in 0..200 {
        if fb == 0.0 || (b - a).abs() <= x_tol {
            return b;
        }
        let mut s = if fa != fc && fb != fc {
            a * fb * fc / ((fa - fb) * (fa - fc))
                + b * fa * fc / ((fb - fa) * (fb - fc))
                + c * fa * fb / ((fc - fa) * (fc - fb))
        } else {
            b - fb * (b - a) / (fb - fa)
        };
        let q = (3.0 * a + b) / 4.0;
        let outside = !((s > q.min(b)) && (s < q.max(b)));
        let slow = if bisected { (s - b).abs() >= (b - c).abs() / 2.0 } else { (s - b).abs() >= (c - d).abs() / 2.0 };
        let tiny = if bisected { (b - c).abs() < x_tol } else { (c - d).abs() < x_tol };
        if outside || slow || tiny {
            s = 0.5 * (a + b);
            bisected = true;
        } else {
            bisected = false;
        }
        let fs = f(s);
        d = c;
        c = b;
        fc = fb;
        if fa * fs < 0.0 {
            b = s;
            fb = fs;
        } else {
            a = s;
            fa = fs;
        }
        if fa.abs() < fb.abs() {
            std::mem::swap(&mut a, &mut b);
            std::mem::swap(&mut fa, &mut fb);
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_find_roots_inside_their_bracket() {
        let f = |x: f64| x.powi(3) - 2.0 * x - 5.0;
        let r = brent(f, 2.0, 3.0, 1e-14);
        assert!(f(r).abs() < 1e-12);
        let r2 = newton_bisect(|x| (f(x), 3.0 * x * x - 2.0), 3.0, 2.0, 1e-14);
        assert!((r - r2).abs() < 1e-12);
        // a derivative that sends Newton far away still stays bracketed
        let g = |x: f64| (x.atan(), 1.0 / (1.0 + x * x));
        let r3 = newton_bisect(g, -1.0, 20.0, 1e-14);
        assert!(r3.abs() < 1e-12);
    }
}
