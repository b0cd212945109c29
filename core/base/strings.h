// String helpers for messages. (Debian's Abseil is built with its own string_view type, so
// absl::StrCat does not accept std::string_view; this small replacement does.)
#pragma once

#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace groomlight {

/// Concatenates anything that streams; floating-point values keep 9 significant digits.
template <typename... Args>
std::string StrCat(const Args&... args) {
    std::ostringstream out;
    out.precision(9);
    (out << ... << args);
    return out.str();
}

/// Splits on any of `separators`, dropping empty pieces.
inline std::vector<std::string_view> SplitAny(std::string_view text, std::string_view separators) {
    std::vector<std::string_view> out;
    size_t start = 0;
    while (start < text.size()) {
        size_t end = text.find_first_of(separators, start);
        if (end == std::string_view::npos) end = text.size();
        if (end > start) out.push_back(text.substr(start, end - start));
        start = end + 1;
    }
    return out;
}

}  // namespace groomlight
