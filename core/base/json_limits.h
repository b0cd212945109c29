// Limits on JSON documents read from users, checked on the raw text before any parser or
// destructor recurses into it: a document nested 200,000 deep would otherwise overflow the stack.
#pragma once

#include <cstddef>
#include <string_view>

#include "core/base/status.h"

namespace groomlight {

/// Deeper than any document we write or read (a manifest's `extra` included).
inline constexpr int kMaxJsonDepth = 64;

/// Fails, naming `label` and the byte offset, where arrays and objects nest deeper than
/// `max_depth`. Brackets inside strings do not count. Says nothing about the text's validity.
Status CheckJsonNesting(std::string_view text, std::string_view label, int max_depth = kMaxJsonDepth);

}  // namespace groomlight
