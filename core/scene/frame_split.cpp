#include "core/scene/frame_split.h"

#include <algorithm>

namespace groomlight::scene {

std::set<size_t> EveryNth(const std::set<size_t>& all, int every) {
    every = std::max(2, every);
    std::set<size_t> out;
    size_t i = 0;
    for (size_t x : all)
        if (int(i++ % size_t(every)) == every / 2) out.insert(x);
    return out;
}

FrameSplit::FrameSplit(const capture::Capture& capture) {
    light_is_test_.resize(capture.lights.size());
    for (size_t l = 0; l < capture.lights.size(); ++l) light_is_test_[l] = capture.IsTestLight(l);
    std::vector<bool> camera_is_test(capture.cameras.size());
    for (size_t c = 0; c < capture.cameras.size(); ++c) camera_is_test[c] = capture.IsTestCamera(c);
    frames_.reserve(capture.frames.size());
    for (const capture::Frame& f : capture.frames) {
        frames_.push_back({camera_is_test[f.camera], light_is_test_[f.light], f.back_lit});
        if (IsTrain(frames_.size() - 1)) {
            train_lights_.insert(f.light);
            train_cameras_.insert(f.camera);
        }
    }
}

size_t FrameSplit::CountTest() const {
    size_t n = 0;
    for (size_t i = 0; i < frames_.size(); ++i) n += IsTest(i);
    return n;
}

}  // namespace groomlight::scene
