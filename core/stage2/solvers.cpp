#include "core/stage2/solvers.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace groomlight::stage2 {

namespace {

// Vector work in fixed chunks over TBB: a dot product sums its chunks' partial sums in order,
// so that it is the same whatever the thread count. (The vectors have millions of entries: done
// serially, they were a tenth of a solve.)
constexpr size_t kChunk = size_t(1) << 14;

template <typename Body>
void ForChunks(size_t n, Body&& body) {  // body(begin, end, chunk)
    size_t chunks = (n + kChunk - 1) / kChunk;
    tbb::parallel_for(size_t(0), chunks, [&](size_t k) { body(k * kChunk, std::min(n, (k + 1) * kChunk), k); });
}

double Dot(const Vector& a, const Vector& b) {
    Vector partial((a.size() + kChunk - 1) / kChunk, 0.0);
    ForChunks(a.size(), [&](size_t i0, size_t i1, size_t k) {
        double s = 0;
        for (size_t i = i0; i < i1; ++i) s += a[i] * b[i];
        partial[k] = s;
    });
    double s = 0;
    for (double v : partial) s += v;
    return s;
}

// a += alpha b
void Axpy(double alpha, const Vector& b, Vector& a) {
    ForChunks(a.size(), [&](size_t i0, size_t i1, size_t) {
        for (size_t i = i0; i < i1; ++i) a[i] += alpha * b[i];
    });
}

// An inner product in row space: this rank's rows, summed over the ranks.
double RowDot(const LeastSquaresProblem& p, const Vector& a, const Vector& b) {
    Vector s{Dot(a, b)};
    if (p.sum_over_ranks) p.sum_over_ranks(s);
    return s[0];
}

// x = A^T y over every rank's rows.
void Adjoint(const LeastSquaresProblem& p, const Vector& y, Vector& x) {
    p.adjoint(y, x);
    if (p.sum_over_ranks) p.sum_over_ranks(x);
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

// x = P y with P = L^-T per block, L the Cholesky factor of the block of A^T A + ridge, and
// its transpose P^T = L^-1. A column whose pivot vanishes (never seen, no ridge) stays zero.
class BlockPreconditioner {
public:
    explicit BlockPreconditioner(const LeastSquaresProblem& p) : n_(p.cols) {
        const bool blocks = p.block > 0 && !p.blocks.empty();
        b_ = blocks ? p.block : 1;
        identity_ = !blocks && p.diagonal.empty() && p.ridge.empty();
        if (identity_) return;
        L_.assign(n_ * b_, 0.0);
        ForBlocks([&](size_t k) {
            double* L = &L_[k * b_ * b_];
            for (size_t i = 0; i < b_; ++i) {
                for (size_t j = 0; j < b_; ++j)
                    L[i * b_ + j] =
                        blocks ? p.blocks[k * b_ * b_ + i * b_ + j] : (p.diagonal.empty() ? 0.0 : p.diagonal[k]);
                if (!p.ridge.empty()) L[i * b_ + i] += p.ridge[k * b_ + i];
            }
            Factor(L);
        });
    }
    void Apply(const Vector& y, Vector& x) const {  // x = L^-T y
        if (identity_) {
            x = y;
            return;
        }
        x.resize(n_);
        ForBlocks([&](size_t k) {
            const double* L = &L_[k * b_ * b_];
            for (size_t jj = b_; jj-- > 0;) {
                size_t j = k * b_ + jj;
                double v = y[j];
                for (size_t i = jj + 1; i < b_; ++i) v -= L[i * b_ + jj] * x[k * b_ + i];
                x[j] = L[jj * b_ + jj] > 0 ? v / L[jj * b_ + jj] : 0.0;
            }
        });
    }
    void ApplyTranspose(Vector& g) const {  // g = L^-1 g, in place
        if (identity_) return;
        ForBlocks([&](size_t k) {
            const double* L = &L_[k * b_ * b_];
            for (size_t i = 0; i < b_; ++i) {
                double v = g[k * b_ + i];
                for (size_t j = 0; j < i; ++j) v -= L[i * b_ + j] * g[k * b_ + j];
                g[k * b_ + i] = L[i * b_ + i] > 0 ? v / L[i * b_ + i] : 0.0;
            }
        });
    }

private:
    template <typename Body>
    void ForBlocks(Body&& body) const {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n_ / b_, std::max<size_t>(1, kChunk / b_)),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t k = r.begin(); k < r.end(); ++k) body(k);
                          });
    }

    // In-place lower Cholesky factor; a pivot at or below 1e-12 of the block's largest diagonal
    // entry (a column the data and ridge do not constrain) becomes a zero column.
    void Factor(double* A) const {
        double top = 0;
        for (size_t i = 0; i < b_; ++i) top = std::max(top, A[i * b_ + i]);
        for (size_t j = 0; j < b_; ++j) {
            double d = A[j * b_ + j];
            for (size_t k = 0; k < j; ++k) d -= A[j * b_ + k] * A[j * b_ + k];
            bool dead = !(d > 1e-12 * top);
            double ljj = dead ? 0.0 : std::sqrt(d);
            A[j * b_ + j] = ljj;
            for (size_t i = j + 1; i < b_; ++i) {
                double v = A[i * b_ + j];
                for (size_t k = 0; k < j; ++k) v -= A[i * b_ + k] * A[j * b_ + k];
                A[i * b_ + j] = dead ? 0.0 : v / ljj;
            }
        }
        for (size_t i = 0; i < b_; ++i)
            for (size_t j = i + 1; j < b_; ++j) A[i * b_ + j] = 0;  // upper part unused
    }

    size_t n_, b_ = 1;
    bool identity_ = false;
    Vector L_;
};

}  // namespace

SolveResult SolveCgls(const LeastSquaresProblem& p, const SolveControl& control) {
    SolveResult result;
    const size_t n = p.cols;
    const bool has_ridge = !p.ridge.empty();
    const BlockPreconditioner P(p);
    Vector sqrt_ridge(has_ridge ? n : 0);
    for (size_t i = 0; i < sqrt_ridge.size(); ++i) sqrt_ridge[i] = std::sqrt(p.ridge[i]);
    Vector y(n, 0.0), x(n, 0.0), r1 = *p.b, r2(has_ridge ? n : 0, 0.0), s(n), t(n), q1, q2(has_ridge ? n : 0);
    auto normal_residual = [&](Vector& out) {  // P^T (A^T r1 + sqrt(ridge) r2)
        Adjoint(p, r1, out);
        if (has_ridge)
            ForChunks(n, [&](size_t i0, size_t i1, size_t) {
                for (size_t i = i0; i < i1; ++i) out[i] += sqrt_ridge[i] * r2[i];
            });
        P.ApplyTranspose(out);
    };
    normal_residual(s);
    Vector dir = s;
    double gamma = Dot(s, s), gamma0 = gamma;
    EarlyStop stop{control, result};
    stop.Record(0, RowDot(p, r1, r1) / double(std::max<size_t>(1, p.rows)), x);
    for (int it = 1; it <= control.max_iterations && gamma > 0; ++it) {
        if (control.cancel && control.cancel->load()) {
            result.cancelled = true;
            break;
        }
        P.Apply(dir, t);
        p.apply(t, q1);
        double qq = RowDot(p, q1, q1);
        if (has_ridge) {
            ForChunks(n, [&](size_t i0, size_t i1, size_t) {
                for (size_t i = i0; i < i1; ++i) q2[i] = sqrt_ridge[i] * t[i];
            });
            qq += Dot(q2, q2);
        }
        if (!(qq > 0)) break;
        double alpha = gamma / qq;
        Axpy(alpha, dir, y);
        Axpy(-alpha, q1, r1);
        Axpy(-alpha, q2, r2);
        normal_residual(s);
        double gamma_new = Dot(s, s);
        double beta = gamma_new / gamma;
        gamma = gamma_new;
        ForChunks(n, [&](size_t i0, size_t i1, size_t) {
            for (size_t i = i0; i < i1; ++i) dir[i] = s[i] + beta * dir[i];
        });
        P.Apply(y, x);
        if (stop.Record(it, RowDot(p, r1, r1) / double(std::max<size_t>(1, p.rows)), x)) break;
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
        return RowDot(p, res, res) / double(std::max<size_t>(1, p.rows));
    };
    stop.Record(0, train_loss(), x);
    for (int it = 1; it <= control.max_iterations; ++it) {
        if (control.cancel && control.cancel->load()) {
            result.cancelled = true;
            break;
        }
        // res holds A x - b from the loss evaluation of the current x.
        Adjoint(p, res, grad);
        if (lr <= 0) {
            // Adam moves every coordinate by about the learning rate: scale it to the magnitude
            // of the Jacobi solution x_q = (A^T b)_q / diag_q (the first gradient is -2 A^T b).
            double sum = 0;
            size_t count = 0;
            for (size_t i = 0; i < n; ++i) {
                double d = (p.diagonal.empty() ? 1.0 : p.diagonal[i]) + (p.ridge.empty() ? 0.0 : p.ridge[i]);
                if (d > 0 && grad[i] != 0) {
                    sum += (grad[i] / d) * (grad[i] / d);
                    ++count;
                }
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
