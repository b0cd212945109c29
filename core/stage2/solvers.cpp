#include "core/stage2/solvers.h"

#include <algorithm>
#include <cmath>

namespace groomlight::stage2 {

namespace {

double Dot(const Vector& a, const Vector& b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
    return s;
}

// Keeps the best held-out iterate and says when to stop for lack of progress.
struct EarlyStop {
    const SolveControl& control;
    SolveResult& result;
    int stale = 0;
    bool first = true;

    bool Record(int iteration, double train_loss, const Vector& x) {
        double heldout = control.validate ? control.validate(x) : train_loss;
        result.history.push_back({iteration, train_loss, heldout});
        if (control.progress) control.progress(iteration, train_loss, heldout);
        if (first || heldout < result.heldout_loss) {
            first = false;
            result.heldout_loss = heldout;
            result.best_iteration = iteration;
            result.x = x;
            stale = 0;
        } else {
            ++stale;
        }
        result.iterations = iteration;
        return control.validate && stale >= control.patience;
    }
};

}  // namespace

SolveResult SolveCgls(const LeastSquaresProblem& p, const SolveControl& control) {
    SolveResult result;
    const size_t n = p.cols;
    const bool has_ridge = !p.ridge.empty();
    // Right preconditioner x = P y, P = 1 / sqrt(diag(A^T A) + ridge).
    Vector P(n, 1.0), sqrt_ridge(has_ridge ? n : 0);
    for (size_t i = 0; i < n; ++i) {
        double d = (p.diagonal.empty() ? 0.0 : p.diagonal[i]) + (has_ridge ? p.ridge[i] : 0.0);
        P[i] = d > 0 ? 1 / std::sqrt(d) : (p.diagonal.empty() ? 1.0 : 0.0);  // never seen: stays 0
        if (has_ridge) sqrt_ridge[i] = std::sqrt(p.ridge[i]);
    }
    Vector y(n, 0.0), x(n, 0.0), r1 = *p.b, r2(has_ridge ? n : 0, 0.0), s(n), t(n), q1, q2(has_ridge ? n : 0), tmp;
    auto normal_residual = [&](Vector& out) {  // P (A^T r1 + sqrt(ridge) r2)
        p.adjoint(r1, out);
        for (size_t i = 0; i < n; ++i) out[i] = P[i] * (out[i] + (has_ridge ? sqrt_ridge[i] * r2[i] : 0.0));
    };
    normal_residual(s);
    Vector dir = s;
    double gamma = Dot(s, s), gamma0 = gamma;
    EarlyStop stop{control, result};
    stop.Record(0, Dot(r1, r1) / double(std::max<size_t>(1, p.rows)), x);
    for (int it = 1; it <= control.max_iterations && gamma > 0; ++it) {
        if (control.cancel && control.cancel->load()) { result.cancelled = true; break; }
        for (size_t i = 0; i < n; ++i) t[i] = P[i] * dir[i];
        p.apply(t, q1);
        double qq = Dot(q1, q1);
        if (has_ridge) {
            for (size_t i = 0; i < n; ++i) q2[i] = sqrt_ridge[i] * t[i];
            qq += Dot(q2, q2);
        }
        if (!(qq > 0)) break;
        double alpha = gamma / qq;
        for (size_t i = 0; i < n; ++i) y[i] += alpha * dir[i];
        for (size_t i = 0; i < r1.size(); ++i) r1[i] -= alpha * q1[i];
        for (size_t i = 0; i < r2.size(); ++i) r2[i] -= alpha * q2[i];
        normal_residual(s);
        double gamma_new = Dot(s, s);
        double beta = gamma_new / gamma;
        gamma = gamma_new;
        for (size_t i = 0; i < n; ++i) dir[i] = s[i] + beta * dir[i];
        for (size_t i = 0; i < n; ++i) x[i] = P[i] * y[i];
        if (stop.Record(it, Dot(r1, r1) / double(std::max<size_t>(1, p.rows)), x)) break;
        if (gamma <= control.tolerance * control.tolerance * gamma0) break;
    }
    return result;
}

SolveResult SolveAdam(const LeastSquaresProblem& p, const SolveControl& control, const AdamOptions& o) {
    SolveResult result;
    const size_t n = p.cols;
    Vector x(n, 0.0), m(n, 0.0), v(n, 0.0), res, grad;
    double lr = o.learning_rate;
    EarlyStop stop{control, result};
    auto train_loss = [&] {
        p.apply(x, res);
        for (size_t i = 0; i < res.size(); ++i) res[i] -= (*p.b)[i];
        return Dot(res, res) / double(std::max<size_t>(1, p.rows));
    };
    stop.Record(0, train_loss(), x);
    for (int it = 1; it <= control.max_iterations; ++it) {
        if (control.cancel && control.cancel->load()) { result.cancelled = true; break; }
        // res holds A x - b from the loss evaluation of the current x.
        p.adjoint(res, grad);
        if (lr <= 0) {
            // Adam moves every coordinate by about the learning rate: scale it to the magnitude
            // of the Jacobi solution x_q = (A^T b)_q / diag_q (the first gradient is -2 A^T b).
            double sum = 0;
            size_t count = 0;
            for (size_t i = 0; i < n; ++i) {
                double d = (p.diagonal.empty() ? 1.0 : p.diagonal[i]) + (p.ridge.empty() ? 0.0 : p.ridge[i]);
                if (d > 0 && grad[i] != 0) { sum += (grad[i] / d) * (grad[i] / d); ++count; }
            }
            lr = count ? 0.1 * std::sqrt(sum / double(count)) : 1e-3;
        }
        for (size_t i = 0; i < n; ++i) {
            double g = 2 * (grad[i] + (p.ridge.empty() ? 0.0 : p.ridge[i] * x[i]));
            m[i] = o.beta1 * m[i] + (1 - o.beta1) * g;
            v[i] = o.beta2 * v[i] + (1 - o.beta2) * g * g;
        }
        double step = lr * std::pow(o.final_fraction, double(it - 1) / std::max(1, control.max_iterations - 1));
        double c1 = 1 - std::pow(o.beta1, it), c2 = 1 - std::pow(o.beta2, it);
        for (size_t i = 0; i < n; ++i) x[i] -= step * (m[i] / c1) / (std::sqrt(v[i] / c2) + o.epsilon);
        if (stop.Record(it, train_loss(), x)) break;
    }
    return result;
}

}  // namespace groomlight::stage2
