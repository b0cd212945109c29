#include "core/base/json_limits.h"

#include "core/base/strings.h"

namespace groomlight {

Status CheckJsonNesting(std::string_view text, std::string_view label, int max_depth) {
    int depth = 0;
    bool in_string = false;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (in_string) {
            if (c == '\\') ++i;  // skips the escaped character, a quote included
            else if (c == '"') in_string = false;
            continue;
        }
        if (c == '"') {
            in_string = true;
        } else if (c == '[' || c == '{') {
            if (++depth > max_depth) {
                return absl::InvalidArgumentError(
                    StrCat(label, ": byte offset ", i, ": JSON nests deeper than ", max_depth, " levels"));
            }
        } else if ((c == ']' || c == '}') && depth > 0) {
            --depth;
        }
    }
    return Status();
}

}  // namespace groomlight
