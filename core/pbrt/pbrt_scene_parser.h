// A checker for pbrt-v4 scene files, written from the format's documentation
// (https://pbrt.org/fileformat-v4) and independent of the exporter: tokens (quoted strings,
// numbers, brackets, directive names, # comments), statements (each directive's positional
// arguments, then a typed parameter list "type name" value | [ values ]), block structure
// (options before WorldBegin, shapes and lights after it, balanced AttributeBegin/End) and the
// documented parameters of what GroomLight writes: the curve shape, the hair material, the
// point light, the perspective camera. Used by the tests to hold the export to the grammar.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace groomlight::pbrt {

struct PbrtParameter {
    std::string type, name;
    std::vector<double> numbers;
    std::vector<std::string> strings;
};

struct PbrtStatement {
    std::string directive;
    std::vector<double> arguments;  ///< positional numbers (LookAt, Transform, Scale, ...)
    std::string kind;  ///< the quoted first argument (Shape "curve", ...), or a name
    std::vector<PbrtParameter> parameters;
    int line = 0;
    const PbrtParameter* Find(const std::string& name) const;
};

struct PbrtParse {
    std::vector<PbrtStatement> statements;
    std::vector<std::string> errors;  ///< "line N: what", empty when the file is valid
};

PbrtParse ParsePbrtScene(const std::string& text);

}  // namespace groomlight::pbrt
