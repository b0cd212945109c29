#include "core/stage2/residual_operator.h"

#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace groomlight::stage2 {

std::vector<SplatCamera> BuildSplatCameras(const splat::StrandGaussians& gaussians,
                                           const std::vector<capture::Camera>& cameras) {
    std::vector<SplatCamera> out;
    for (const capture::Camera& cam : cameras) {
        SplatCamera sc;
        sc.camera = cam;
        sc.weights = splat::ComputeCompositingWeights(gaussians, cam);
        sc.local_of.assign(gaussians.gaussians.size(), -1);
        for (uint32_t& g : sc.weights.gaussian) {
            if (sc.local_of[g] < 0) {
                sc.local_of[g] = int32_t(sc.local_gaussians.size());
                sc.local_gaussians.push_back(g);
            }
            g = uint32_t(sc.local_of[g]);
        }
        out.push_back(std::move(sc));
    }
    return out;
}

ResidualOperator::ResidualOperator(const ResidualConfig& config, const splat::StrandGaussians& gaussians,
                                   const std::vector<SplatCamera>& cameras, std::vector<ResidualFrame> frames)
    : config_(config), gaussians_(&gaussians), cameras_(&cameras), frames_(std::move(frames)) {
    frames_of_camera_.resize(cameras.size());
    for (size_t n = 0; n < frames_.size(); ++n) {
        frames_of_camera_[frames_[n].camera].push_back(n);
        row_offset_.push_back(row_offset_.back() + 3 * frames_[n].pixels.size());
    }
    cols_ = gaussians.num_strands() * config.per_strand();

    // Frames of one light (same position, same visibility) share a slot.
    std::vector<size_t> slot_frame;  // a frame of each slot
    for (size_t n = 0; n < frames_.size(); ++n) {
        const ResidualFrame& f = frames_[n];
        size_t slot = 0;
        while (slot < slot_frame.size() &&
               !(frames_[slot_frame[slot]].light.position == f.light.position &&
                 frames_[slot_frame[slot]].visibility == f.visibility))
            ++slot;
        if (slot == slot_frame.size()) slot_frame.push_back(n);
        light_slot_.push_back(uint32_t(slot));
    }
    const size_t G = gaussians.gaussians.size();
    light_stride_ = 1 + size_t(config.nl());
    light_terms_.assign(slot_frame.size() * G * light_stride_, 0.0);
    tbb::parallel_for(size_t(0), G, [&](size_t i) {
        for (size_t slot = 0; slot < slot_frame.size(); ++slot) {
            const ResidualFrame& f = frames_[slot_frame[slot]];
            double* t = &light_terms_[(slot * G + i) * light_stride_];
            Vec3d w;
            double v = f.visibility ? double((*f.visibility)[i]) : 1.0;
            t[0] = FibreIrradiance(gaussians.gaussians[i], f.light.position, w) * v;
            splat::EvalSh(config.light_degree, w, t + 1);
        }
    });
}

namespace {

// What the per-Gaussian pass hands to A and A^T for one (Gaussian, camera).
struct GaussianView {
    uint32_t global = 0;
    int32_t local = -1;
    double yv[splat::kMaxShCount];
    AnchorPair anchors;
};

}  // namespace

template <typename PerCamera>
void ResidualOperator::ForEachGaussianView(size_t strand, PerCamera&& fn) const {
    const auto& set = *gaussians_;
    for (uint32_t i = set.strand_begin[strand]; i < set.strand_begin[strand + 1]; ++i) {
        const splat::Gaussian3D& g = set.gaussians[i];
        for (size_t v = 0; v < cameras_->size(); ++v) {
            if (frames_of_camera_[v].empty()) continue;
            GaussianView view;
            view.global = i;
            view.local = (*cameras_)[v].local_of[i];
            if (view.local < 0) continue;
            splat::EvalSh(config_.view_degree, Normalize(Vec3d(g.mean) - (*cameras_)[v].camera.Position()), view.yv);
            view.anchors = AnchorsAt(config_.anchors, g.s);
            fn(v, view);
        }
    }
}

void ResidualOperator::Apply(const std::vector<double>& x, std::vector<double>& y) const {
    const int nv = config_.nv(), nl = config_.nl();
    // Per frame, the colour of every Gaussian its camera sees.
    std::vector<std::vector<float>>& colors = colors_;
    colors.resize(frames_.size());
    for (size_t n = 0; n < frames_.size(); ++n)
        colors[n].assign(3 * (*cameras_)[frames_[n].camera].local_gaussians.size(), 0.f);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, gaussians_->num_strands()), [&](const tbb::blocked_range<size_t>& r) {
            double u[3][splat::kMaxShCount], e[3];
            for (size_t s = r.begin(); s < r.end(); ++s) {
                ForEachGaussianView(s, [&](size_t v, const GaussianView& view) {
                    // u_c = sum_a lambda_a C_{a,c}^T Y_v: the view contracted once per camera.
                    for (int c = 0; c < 3; ++c) {
                        std::fill(u[c], u[c] + nl, 0.0);
                        for (int side = 0; side < 2; ++side) {
                            float w = side == 0 ? view.anchors.w0 : view.anchors.w1;
                            if (w == 0) continue;
                            const double* C =
                                &x[CoefficientOffset(config_, s, side == 0 ? view.anchors.a0 : view.anchors.a1, c)];
                            for (int jv = 0; jv < nv; ++jv) {
                                double a = w * view.yv[jv];
                                for (int jl = 0; jl < nl; ++jl) u[c][jl] += a * C[jv * nl + jl];
                            }
                        }
                    }
                    for (size_t n : frames_of_camera_[v]) {
                        const double* yl = LightAt(n, view.global, e);
                        for (int c = 0; c < 3; ++c) {
                            double dot = 0;
                            for (int jl = 0; jl < nl; ++jl) dot += u[c][jl] * yl[jl];
                            colors[n][3 * size_t(view.local) + size_t(c)] = float(e[c] * dot);
                        }
                    }
                });
            }
        });
    y.assign(rows(), 0.0);
    tbb::parallel_for(size_t(0), frames_.size(), [&](size_t n) {
        const splat::CompositingWeights& w = (*cameras_)[frames_[n].camera].weights;
        double* out = &y[row_offset_[n]];
        for (size_t k = 0; k < frames_[n].pixels.size(); ++k) {
            uint32_t p = frames_[n].pixels[k];
            double acc[3] = {0, 0, 0};
            for (uint32_t j = w.pixel_begin[p]; j < w.pixel_begin[p + 1]; ++j)
                for (int c = 0; c < 3; ++c)
                    acc[c] += double(w.weight[j]) * colors[n][3 * size_t(w.gaussian[j]) + size_t(c)];
            for (int c = 0; c < 3; ++c) out[3 * k + size_t(c)] = acc[c];
        }
    });
}

void ResidualOperator::ApplyAdjoint(const std::vector<double>& y, std::vector<double>& x) const {
    const int nv = config_.nv(), nl = config_.nl();
    // Colour backward per frame: g_i = sum_p w(p, i) r_p.
    std::vector<std::vector<double>>& grads = grads_;
    grads.resize(frames_.size());
    tbb::parallel_for(size_t(0), frames_.size(), [&](size_t n) {
        const SplatCamera& cam = (*cameras_)[frames_[n].camera];
        std::vector<double>& g = grads[n];
        g.assign(3 * cam.local_gaussians.size(), 0.0);
        const double* in = &y[row_offset_[n]];
        for (size_t k = 0; k < frames_[n].pixels.size(); ++k) {
            uint32_t p = frames_[n].pixels[k];
            for (uint32_t j = cam.weights.pixel_begin[p]; j < cam.weights.pixel_begin[p + 1]; ++j)
                for (int c = 0; c < 3; ++c)
                    g[3 * size_t(cam.weights.gaussian[j]) + size_t(c)] +=
                        double(cam.weights.weight[j]) * in[3 * k + size_t(c)];
        }
    });
    x.assign(cols_, 0.0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, gaussians_->num_strands()), [&](const tbb::blocked_range<size_t>& r) {
            double h[3][splat::kMaxShCount], e[3];
            for (size_t s = r.begin(); s < r.end(); ++s) {
                ForEachGaussianView(s, [&](size_t v, const GaussianView& view) {
                    // h_c = sum over the camera's frames of exposure E g_i Y_l, then C_a += lambda Y_v h^T.
                    for (auto& hc : h) std::fill(hc, hc + nl, 0.0);
                    for (size_t n : frames_of_camera_[v]) {
                        const double* yl = LightAt(n, view.global, e);
                        for (int c = 0; c < 3; ++c) {
                            double a = e[c] * grads[n][3 * size_t(view.local) + size_t(c)];
                            if (a == 0) continue;
                            for (int jl = 0; jl < nl; ++jl) h[c][jl] += a * yl[jl];
                        }
                    }
                    for (int c = 0; c < 3; ++c) {
                        for (int side = 0; side < 2; ++side) {
                            float w = side == 0 ? view.anchors.w0 : view.anchors.w1;
                            if (w == 0) continue;
                            double* C =
                                &x[CoefficientOffset(config_, s, side == 0 ? view.anchors.a0 : view.anchors.a1, c)];
                            for (int jv = 0; jv < nv; ++jv) {
                                double a = w * view.yv[jv];
                                for (int jl = 0; jl < nl; ++jl) C[jv * nl + jl] += a * h[c][jl];
                            }
                        }
                    }
                });
            }
        });
}

std::vector<double> ResidualOperator::ApproxDiagonal() const {
    const int nv = config_.nv(), nl = config_.nl();
    std::vector<std::vector<double>> w2 = SquaredWeights();
    std::vector<double> d(cols_, 0.0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, gaussians_->num_strands()), [&](const tbb::blocked_range<size_t>& r) {
            double h[3][splat::kMaxShCount], e[3];
            for (size_t s = r.begin(); s < r.end(); ++s) {
                ForEachGaussianView(s, [&](size_t v, const GaussianView& view) {
                    for (auto& hc : h) std::fill(hc, hc + nl, 0.0);
                    for (size_t n : frames_of_camera_[v]) {
                        const double* yl = LightAt(n, view.global, e);
                        double ww = w2[n][size_t(view.local)];
                        for (int c = 0; c < 3; ++c)
                            for (int jl = 0; jl < nl; ++jl) h[c][jl] += ww * e[c] * e[c] * yl[jl] * yl[jl];
                    }
                    for (int c = 0; c < 3; ++c) {
                        for (int side = 0; side < 2; ++side) {
                            float w = side == 0 ? view.anchors.w0 : view.anchors.w1;
                            if (w == 0) continue;
                            double* D =
                                &d[CoefficientOffset(config_, s, side == 0 ? view.anchors.a0 : view.anchors.a1, c)];
                            for (int jv = 0; jv < nv; ++jv) {
                                double a = double(w) * w * view.yv[jv] * view.yv[jv];
                                for (int jl = 0; jl < nl; ++jl) D[jv * nl + jl] += a * h[c][jl];
                            }
                        }
                    }
                });
            }
        });
    return d;
}

const double* ResidualOperator::LightAt(size_t frame, uint32_t gaussian, double e[3]) const {
    const double* terms =
        &light_terms_[(size_t(light_slot_[frame]) * gaussians_->gaussians.size() + gaussian) * light_stride_];
    const ResidualFrame& f = frames_[frame];
    for (int ch = 0; ch < 3; ++ch) e[ch] = terms[0] * f.exposure * f.light.intensity[size_t(ch)];
    return terms + 1;
}

std::vector<std::vector<double>> ResidualOperator::SquaredWeights() const {
    // Per frame and Gaussian: sum over its masked pixels of w^2.
    std::vector<std::vector<double>> w2(frames_.size());
    tbb::parallel_for(size_t(0), frames_.size(), [&](size_t n) {
        const SplatCamera& cam = (*cameras_)[frames_[n].camera];
        w2[n].assign(cam.local_gaussians.size(), 0.0);
        for (uint32_t p : frames_[n].pixels)
            for (uint32_t j = cam.weights.pixel_begin[p]; j < cam.weights.pixel_begin[p + 1]; ++j)
                w2[n][cam.weights.gaussian[j]] += double(cam.weights.weight[j]) * cam.weights.weight[j];
    });
    return w2;
}

std::vector<double> ResidualOperator::ApproxBlockDiagonal() const {
    const int nv = config_.nv(), nl = config_.nl();
    const size_t b = block_size();
    std::vector<std::vector<double>> w2 = SquaredWeights();
    std::vector<double> blocks(cols_ * b, 0.0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, gaussians_->num_strands()), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<double> H(3 * size_t(nl * nl));  // per channel: sum over frames of w^2 e^2 Y_l Y_l^T
            double e[3];
            for (size_t s = r.begin(); s < r.end(); ++s) {
                ForEachGaussianView(s, [&](size_t v, const GaussianView& view) {
                    std::fill(H.begin(), H.end(), 0.0);
                    for (size_t n : frames_of_camera_[v]) {
                        const double* yl = LightAt(n, view.global, e);
                        double ww = w2[n][size_t(view.local)];
                        for (int c = 0; c < 3; ++c) {
                            double a = ww * e[c] * e[c];
                            if (a == 0) continue;
                            double* Hc = &H[size_t(c * nl * nl)];
                            for (int i = 0; i < nl; ++i)
                                for (int j = 0; j < nl; ++j) Hc[i * nl + j] += a * yl[i] * yl[j];
                        }
                    }
                    // Block += lambda^2 (Y_v Y_v^T) kron H, row (jv, jl), column (jv', jl').
                    for (int c = 0; c < 3; ++c) {
                        const double* Hc = &H[size_t(c * nl * nl)];
                        for (int side = 0; side < 2; ++side) {
                            float w = side == 0 ? view.anchors.w0 : view.anchors.w1;
                            if (w == 0) continue;
                            size_t q0 = CoefficientOffset(config_, s, side == 0 ? view.anchors.a0 : view.anchors.a1, c);
                            double* B = &blocks[q0 * b];
                            for (int jv = 0; jv < nv; ++jv)
                                for (int kv = 0; kv < nv; ++kv) {
                                    double a = double(w) * w * view.yv[jv] * view.yv[kv];
                                    for (int jl = 0; jl < nl; ++jl) {
                                        double* row = &B[size_t(jv * nl + jl) * b + size_t(kv * nl)];
                                        for (int kl = 0; kl < nl; ++kl) row[kl] += a * Hc[jl * nl + kl];
                                    }
                                }
                        }
                    }
                });
            }
        });
    return blocks;
}

}  // namespace groomlight::stage2
