#include "core/pbrt/pbrt_scene_parser.h"

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <set>

namespace groomlight::pbrt {

namespace {

struct Token {
    enum Kind { kWord, kString, kOpen, kClose } kind;
    std::string text;
    int line;
};

std::vector<Token> Tokenize(const std::string& s, std::vector<std::string>& errors) {
    std::vector<Token> out;
    int line = 1;
    for (size_t i = 0; i < s.size();) {
        char c = s[i];
        if (c == '\n') {
            ++line;
            ++i;
            continue;
        }
        if (std::isspace(static_cast<unsigned char>(c))) {
            ++i;
            continue;
        }
        if (c == '#') {
            while (i < s.size() && s[i] != '\n') ++i;
            continue;
        }
        if (c == '[') {
            out.push_back({Token::kOpen, "[", line});
            ++i;
            continue;
        }
        if (c == ']') {
            out.push_back({Token::kClose, "]", line});
            ++i;
            continue;
        }
        if (c == '"') {
            std::string text;
            size_t j = i + 1;
            for (; j < s.size() && s[j] != '"'; ++j) {
                if (s[j] == '\n') break;
                if (s[j] == '\\' && j + 1 < s.size()) ++j;
                text += s[j];
            }
            if (j >= s.size() || s[j] != '"') {
                errors.push_back("line " + std::to_string(line) + ": unterminated string");
                return out;
            }
            out.push_back({Token::kString, text, line});
            i = j + 1;
            continue;
        }
        size_t j = i;
        while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j])) && s[j] != '[' && s[j] != ']' &&
               s[j] != '"' && s[j] != '#')
            ++j;
        out.push_back({Token::kWord, s.substr(i, j - i), line});
        i = j;
    }
    return out;
}

bool ParseNumber(const std::string& w, double& v) {
    if (w.empty()) return false;
    char* end = nullptr;
    v = std::strtod(w.c_str(), &end);
    return end == w.c_str() + w.size() && std::isfinite(v);
}

const std::set<std::string> kNoArguments{"WorldBegin", "AttributeBegin",     "AttributeEnd",
                                         "Identity",   "ReverseOrientation", "ObjectEnd"};
const std::map<std::string, int> kNumberArguments{{"Translate", 3}, {"Scale", 3},      {"Rotate", 4},
                                                  {"LookAt", 9},    {"Transform", 16}, {"ConcatTransform", 16}};
const std::set<std::string> kNameOnly{"NamedMaterial",     "ObjectBegin", "ObjectInstance", "CoordinateSystem",
                                      "CoordSysTransform", "Include",     "Import",         "ColorSpace"};
const std::set<std::string> kWithParameters{
    "Camera",      "Sampler",         "Film",     "Integrator",        "Accelerator",     "PixelFilter", "Shape",
    "LightSource", "AreaLightSource", "Material", "MakeNamedMaterial", "MakeNamedMedium", "Attribute",   "Option",
    "Texture"};
const std::set<std::string> kOptionsOnly{"Camera", "Sampler", "Film", "Integrator", "Accelerator", "PixelFilter"};
const std::set<std::string> kWorldOnly{
    "Shape",          "LightSource",  "AreaLightSource", "Material",  "MakeNamedMaterial", "NamedMaterial",
    "AttributeBegin", "AttributeEnd", "ObjectBegin",     "ObjectEnd", "ObjectInstance",    "Texture"};
// Parameter types and how many numbers make one value (0: strings; -1: spectrum, numbers or a name).
const std::map<std::string, int> kTypes{{"integer", 1}, {"float", 1},   {"point2", 2},  {"vector2", 2},
                                        {"point3", 3},  {"vector3", 3}, {"normal", 3},  {"normal3", 3},
                                        {"point", 3},   {"vector", 3},  {"rgb", 3},     {"blackbody", 1},
                                        {"bool", 0},    {"string", 0},  {"texture", 0}, {"spectrum", -1}};

}  // namespace

const PbrtParameter* PbrtStatement::Find(const std::string& name) const {
    for (const PbrtParameter& p : parameters)
        if (p.name == name) return &p;
    return nullptr;
}

namespace {

// The parser and checker of one scene, in two passes: statements (directives with their
// arguments and typed parameters), then the block structure and the documented parameters of
// what GroomLight writes.
class SceneParser {
public:
    explicit SceneParser(const std::string& text) { t_ = Tokenize(text, r_.errors); }

    PbrtParse Run() {
        while (i_ < t_.size()) ParseStatement();
        for (const PbrtStatement& st : r_.statements) Check(st);
        if (depth_ != 0)
            r_.errors.push_back("end of file: " + std::to_string(depth_) + " AttributeBegin without AttributeEnd");
        if (!world_) r_.errors.push_back("end of file: no WorldBegin");
        return std::move(r_);
    }

private:
    void Error(int line, const std::string& what) { r_.errors.push_back("line " + std::to_string(line) + ": " + what); }

    // ---- statements ----

    void ParseStatement() {
        if (t_[i_].kind != Token::kWord) {
            Error(t_[i_].line, "expected a directive, got '" + t_[i_].text + "'");
            ++i_;
            return;
        }
        PbrtStatement st;
        st.directive = t_[i_].text;
        st.line = t_[i_].line;
        ++i_;
        if (kNoArguments.count(st.directive)) {
        } else if (auto n = kNumberArguments.find(st.directive); n != kNumberArguments.end()) {
            ParseNumbers(st, n->second);
        } else if (kNameOnly.count(st.directive) || kWithParameters.count(st.directive)) {
            if (st.directive != "Option") ParseNames(st, st.directive == "Texture" ? 3 : 1);
            while (kWithParameters.count(st.directive) && i_ < t_.size() && t_[i_].kind == Token::kString)
                ParseParameter(st);
        } else {
            Error(st.line, "unknown directive '" + st.directive + "'");
            while (i_ < t_.size() && t_[i_].kind != Token::kWord) ++i_;  // resynchronise
            return;
        }
        r_.statements.push_back(std::move(st));
    }

    // `count` numbers, bracketed or not.
    void ParseNumbers(PbrtStatement& st, int count) {
        const bool bracket = i_ < t_.size() && t_[i_].kind == Token::kOpen;
        if (bracket) ++i_;
        for (int k = 0; k < count; ++k, ++i_) {
            double v;
            if (i_ >= t_.size() || t_[i_].kind != Token::kWord || !ParseNumber(t_[i_].text, v)) {
                Error(st.line, st.directive + ": expected " + std::to_string(count) + " numbers");
                break;
            }
            st.arguments.push_back(v);
        }
        if (!bracket) return;
        if (i_ < t_.size() && t_[i_].kind == Token::kClose) ++i_;
        else Error(st.line, st.directive + ": missing ']'");
    }

    void ParseNames(PbrtStatement& st, int names) {
        for (int k = 0; k < names; ++k, ++i_) {
            if (i_ >= t_.size() || t_[i_].kind != Token::kString) {
                Error(st.line, st.directive + ": expected a quoted name");
                break;
            }
            st.kind += (k ? " " : "") + t_[i_].text;
        }
    }

    // "type name" then one value or [ values ].
    void ParseParameter(PbrtStatement& st) {
        PbrtParameter p;
        const std::string decl = t_[i_].text;
        const size_t space = decl.find(' ');
        p.type = decl.substr(0, space);
        p.name = space == std::string::npos ? "" : decl.substr(decl.find_first_not_of(' ', space));
        const int line = t_[i_].line;
        ++i_;
        auto type = kTypes.find(p.type);
        if (type == kTypes.end() || p.name.empty() || p.name.find(' ') != std::string::npos)
            Error(line, st.directive + ": bad parameter declaration \"" + decl + "\"");
        std::vector<Token> values;
        if (i_ < t_.size() && t_[i_].kind == Token::kOpen) {
            ++i_;
            while (i_ < t_.size() && t_[i_].kind != Token::kClose) values.push_back(t_[i_++]);
            if (i_ < t_.size()) ++i_;
            else Error(line, "missing ']' for \"" + decl + "\"");
        } else if (i_ < t_.size()) {
            values.push_back(t_[i_++]);
        }
        if (values.empty()) Error(line, "\"" + decl + "\" has no value");
        for (const Token& v : values) {
            double x;
            if (v.kind == Token::kString) p.strings.push_back(v.text);
            else if (v.kind == Token::kWord && ParseNumber(v.text, x)) p.numbers.push_back(x);
            else if (v.kind == Token::kWord && (v.text == "true" || v.text == "false")) p.strings.push_back(v.text);
            else Error(line, "\"" + decl + "\": bad value '" + v.text + "'");
        }
        if (type != kTypes.end()) CheckValues(p, type->second, decl, line);
        st.parameters.push_back(std::move(p));
    }

    void CheckValues(const PbrtParameter& p, int per, const std::string& decl, int line) {
        if (per > 0 && (!p.strings.empty() || p.numbers.size() % size_t(per) != 0))
            Error(line, "\"" + decl + "\": expected numbers in groups of " + std::to_string(per));
        if (per == 0 && !p.numbers.empty()) Error(line, "\"" + decl + "\": expected quoted values");
        if (p.type == "bool")
            for (const std::string& s : p.strings)
                if (s != "true" && s != "false") Error(line, "\"" + decl + "\": not true or false");
        if (p.type == "integer")
            for (double x : p.numbers)
                if (x != std::floor(x)) Error(line, "\"" + decl + "\": not an integer");
        if (p.type == "spectrum" && !p.strings.empty() && !p.numbers.empty())
            Error(line, "\"" + decl + "\": mixed values");
    }

    // ---- checks ----

    const PbrtParameter* Number(const PbrtStatement& st, const std::string& name, const std::string& type,
                                size_t count) {
        const PbrtParameter* p = st.Find(name);
        if (!p) return nullptr;
        if (p->type != type) Error(st.line, st.kind + ": \"" + name + "\" must be " + type);
        else if (count && p->numbers.size() != count)
            Error(st.line, st.kind + ": \"" + name + "\" must have " + std::to_string(count) + " value(s)");
        return p;
    }

    std::string Word(const PbrtStatement& st, const std::string& name) {
        const PbrtParameter* p = st.Find(name);
        if (!p) return "";
        if (p->type != "string" || p->strings.size() != 1) {
            Error(st.line, st.kind + ": \"" + name + "\" must be one string");
            return "";
        }
        return p->strings[0];
    }

    void Check(const PbrtStatement& st) {
        if (st.directive == "WorldBegin") {
            if (world_) Error(st.line, "a second WorldBegin");
            world_ = true;
            return;
        }
        if (kOptionsOnly.count(st.directive) && world_) Error(st.line, st.directive + " after WorldBegin");
        if (kWorldOnly.count(st.directive) && !world_) Error(st.line, st.directive + " before WorldBegin");
        if (st.directive == "AttributeBegin") ++depth_;
        if (st.directive == "AttributeEnd" && --depth_ < 0) {
            Error(st.line, "AttributeEnd without AttributeBegin");
            depth_ = 0;
        }
        if (st.directive == "NamedMaterial" && !materials_.count(st.kind))
            Error(st.line, "NamedMaterial \"" + st.kind + "\" was never made");
        std::string material_type = st.directive == "Material" ? st.kind
            : st.directive == "MakeNamedMaterial"              ? Word(st, "type")
                                                               : "";
        if (st.directive == "MakeNamedMaterial") {
            if (material_type.empty()) Error(st.line, "MakeNamedMaterial \"" + st.kind + "\" has no \"string type\"");
            materials_.insert(st.kind);
        }
        if (material_type == "hair") CheckHair(st);
        if (st.directive == "Shape" && st.kind == "curve") CheckCurve(st);
        if (st.directive == "LightSource" && st.kind == "point") {
            Number(st, "from", "point3", 1 * 3);
            if (const PbrtParameter* I = st.Find("I");
                I && I->type != "rgb" && I->type != "spectrum" && I->type != "blackbody")
                Error(st.line, "point light: \"I\" must be a spectrum");
        }
        if (st.directive == "Camera" && st.kind == "perspective") {
            if (const PbrtParameter* f = Number(st, "fov", "float", 1);
                f && f->numbers.size() == 1 && !(f->numbers[0] > 0 && f->numbers[0] < 180))
                Error(st.line, "perspective: \"fov\" outside (0, 180)");
            Number(st, "screenwindow", "float", 4);
        }
        if (st.directive == "Film") {
            for (const char* res : {"xresolution", "yresolution"})
                if (const PbrtParameter* p = Number(st, res, "integer", 1);
                    p && p->numbers.size() == 1 && !(p->numbers[0] >= 1))
                    Error(st.line, std::string("film: \"") + res + "\" must be >= 1");
        }
    }

    void CheckHair(const PbrtStatement& st) {
        static const std::set<std::string> known{"type",      "sigma_a",     "reflectance",  "color",
                                                 "eumelanin", "pheomelanin", "eta",          "beta_m",
                                                 "beta_n",    "alpha",       "displacement", "normalmap"};
        for (const PbrtParameter& p : st.parameters)
            if (!known.count(p.name)) Error(st.line, "hair: unknown parameter \"" + p.name + "\"");
        if (const PbrtParameter* sa = st.Find("sigma_a")) {
            if (sa->type != "rgb" && sa->type != "spectrum")
                Error(st.line, "hair: \"sigma_a\" must be rgb or spectrum");
            for (double v : sa->numbers)
                if (v < 0) Error(st.line, "hair: negative sigma_a");
        }
        for (const char* name : {"beta_m", "beta_n"})
            if (const PbrtParameter* b = Number(st, name, "float", 1);
                b && b->numbers.size() == 1 && !(b->numbers[0] >= 0.01 && b->numbers[0] <= 1))
                Error(st.line, std::string("hair: \"") + name + "\" outside [0.01, 1]");
        if (const PbrtParameter* e = Number(st, "eta", "float", 1); e && e->numbers.size() == 1 && !(e->numbers[0] > 0))
            Error(st.line, "hair: \"eta\" must be > 0");
        Number(st, "alpha", "float", 1);
    }

    void CheckCurve(const PbrtStatement& st) {
        const PbrtParameter* P = Number(st, "P", "point3", 0);
        if (!P) {
            Error(st.line, "curve: no \"point3 P\"");
            return;
        }
        std::string basis = Word(st, "basis"), type = Word(st, "type");
        if (basis.empty()) basis = "bezier";
        if (type.empty()) type = "flat";
        int degree = 3;
        if (const PbrtParameter* d = Number(st, "degree", "integer", 1); d && d->numbers.size() == 1)
            degree = int(d->numbers[0]);
        if (degree != 2 && degree != 3) Error(st.line, "curve: \"degree\" must be 2 or 3");
        if (basis != "bezier" && basis != "bspline") Error(st.line, "curve: unknown basis \"" + basis + "\"");
        if (type != "flat" && type != "ribbon" && type != "cylinder")
            Error(st.line, "curve: unknown type \"" + type + "\"");
        const size_t n = P->numbers.size() / 3;
        size_t segments = 0;
        if (n < size_t(degree) + 1) Error(st.line, "curve: fewer than degree + 1 control points");
        else if (basis == "bezier" && (n - 1) % size_t(degree) != 0)
            Error(st.line, "curve: a Bezier curve needs degree x segments + 1 control points");
        else segments = basis == "bezier" ? (n - 1) / size_t(degree) : n - size_t(degree);
        if (type == "ribbon") {
            const PbrtParameter* N = Number(st, "N", "normal", 0);
            if (!N || N->numbers.size() / 3 != segments + 1)
                Error(st.line, "curve: a ribbon needs segments + 1 normals");
        }
        for (const char* w : {"width", "width0", "width1"})
            if (const PbrtParameter* p = Number(st, w, "float", 1); p && p->numbers.size() == 1 && !(p->numbers[0] > 0))
                Error(st.line, std::string("curve: \"") + w + "\" must be > 0");
    }

    std::vector<Token> t_;
    size_t i_ = 0;
    PbrtParse r_;
    bool world_ = false;
    int depth_ = 0;
    std::set<std::string> materials_;
};

}  // namespace

PbrtParse ParsePbrtScene(const std::string& text) { return SceneParser(text).Run(); }

}  // namespace groomlight::pbrt
