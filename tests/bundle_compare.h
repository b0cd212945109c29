// Two fits' bundles compared number by number within a relative tolerance: what fits split over
// ranks (whose sums add in another order) are held to.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/capture/image_io.h"

namespace groomlight {
namespace {

inline nlohmann::json ReadBundleJson(const std::filesystem::path& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

// Every number of two appearance.json files within `tolerance` (relative), timings and memory aside.
void ExpectSameNumbers(const nlohmann::json& a, const nlohmann::json& b, const std::string& where, double tolerance) {
    for (const char* differs : {"seconds", "rss", "resumed_from"})
        if (where.find(differs) != std::string::npos) return;
    ASSERT_EQ(a.type(), b.type()) << where;
    if (a.is_object()) {
        for (auto it = a.begin(); it != a.end(); ++it) {
            ASSERT_TRUE(b.contains(it.key())) << where << "/" << it.key();
            ExpectSameNumbers(it.value(), b[it.key()], where + "/" + it.key(), tolerance);
        }
    } else if (a.is_array()) {
        ASSERT_EQ(a.size(), b.size()) << where;
        for (size_t i = 0; i < a.size(); ++i) ExpectSameNumbers(a[i], b[i], where + "/" + std::to_string(i), tolerance);
    } else if (a.is_number_float()) {
        const double x = a.get<double>(), y = b.get<double>();
        EXPECT_LE(std::abs(x - y), tolerance * std::max({std::abs(x), std::abs(y), 1e-6})) << where;
    } else if (where.find("generator") == std::string::npos) {
        EXPECT_EQ(a, b) << where;
    }
}

void ExpectSameVolume(const std::filesystem::path& a, const std::filesystem::path& b, double tolerance) {
    auto x = capture::ReadImage(a), y = capture::ReadImage(b);
    ASSERT_TRUE(x.ok() && y.ok()) << a << " " << b;
    ASSERT_EQ(x->pixels.size(), y->pixels.size());
    for (size_t i = 0; i < x->pixels.size(); ++i)
        EXPECT_LE(std::abs(x->pixels[i] - y->pixels[i]), tolerance * std::max(1e-6f, std::abs(x->pixels[i])))
            << a << " texel value " << i;
}

void ExpectBundlesWithin(const std::filesystem::path& a, const std::filesystem::path& b, double tolerance) {
    ExpectSameNumbers(ReadBundleJson(a / "appearance.json"), ReadBundleJson(b / "appearance.json"), "", tolerance);
    ExpectSameVolume(a / "sigma_a.exr", b / "sigma_a.exr", tolerance);
    ExpectSameVolume(a / "rotation.exr", b / "rotation.exr", tolerance);
}

}  // namespace
}  // namespace groomlight
