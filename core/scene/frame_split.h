// The roles of a capture's frames, decided in one place for both stages, evaluation and the
// tools: the manifest's splits make the test frames (novel views and novel lights); back-lit
// frames are left out of training and scoring unless asked for; the training frames' lights
// and cameras are what a stage holds back from (every n-th) to choose its model.
#pragma once

#include <set>
#include <vector>

#include "core/capture/manifest.h"

namespace groomlight::scene {

/// Every n-th member of `all` (n below 2 counts as 2, so never all of them), counted from the
/// middle of the first n: how both stages pick the training lights and cameras they hold back.
std::set<size_t> EveryNth(const std::set<size_t>& all, int every);

class FrameSplit {
public:
    explicit FrameSplit(const capture::Capture& capture);

    size_t num_frames() const { return frames_.size(); }
    bool IsNovelView(size_t frame) const { return frames_[frame].novel_view; }
    bool IsNovelLight(size_t frame) const { return frames_[frame].novel_light; }
    /// A held-out frame: its camera or its light is in the manifest's splits.
    bool IsTest(size_t frame) const { return IsNovelView(frame) || IsNovelLight(frame); }
    bool IsBackLit(size_t frame) const { return frames_[frame].back_lit; }
    /// A test frame that is scored: not back-lit.
    bool IsScoredTest(size_t frame) const { return IsTest(frame) && !IsBackLit(frame); }
    /// A frame a fit may train on (or hold back from training): not a test frame, and not
    /// back-lit unless `use_back_lit`.
    bool IsTrain(size_t frame, bool use_back_lit = false) const {
        return !IsTest(frame) && (use_back_lit || !IsBackLit(frame));
    }
    size_t CountTest() const;

    /// The lights and cameras of the training frames (back-lit ones left out).
    const std::set<size_t>& train_lights() const { return train_lights_; }
    const std::set<size_t>& train_cameras() const { return train_cameras_; }
    bool IsTestLight(size_t light) const { return light_is_test_[light]; }

private:
    struct Role {
        bool novel_view = false, novel_light = false, back_lit = false;
    };
    std::vector<Role> frames_;
    std::vector<bool> light_is_test_;
    std::set<size_t> train_lights_, train_cameras_;
};

}  // namespace groomlight::scene
