#pragma once
// Method parameters. Each method's Schema is the one source from which the CLI options, the
// server's request validation, the OpenAPI document and the web controls are made.
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/math.h"
#include "scene/camera.h"

namespace ml {

using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;

// A parameter that is missing, unknown, of the wrong type, non-finite or out of range.
class ParamError : public std::invalid_argument {
public:
    ParamError(std::string field, const std::string& message)
        : std::invalid_argument(field + ": " + message), field_(std::move(field)) {}
    const std::string& field() const { return field_; }

private:
    std::string field_;
};

enum class ParamType { integer, number, boolean, choice, camera, pixel };

// Which integers of its range a parameter takes: a shadow map's texels across are even (a hemicube's
// side faces are half tiles), an imperfect one's a power of two (pull-push halves them level by level).
enum class IntegerValues { all, even, powers_of_two };

struct ParamSpec {
    std::string name;
    ParamType type;
    json default_value;  // null: "use the scene's" (camera) or "none" (pixel)
    std::optional<double> min, max;
    std::vector<std::string> choices;
    std::string help;
    IntegerValues values = IntegerValues::all;  // integers: which of the range
};

class Params;

class Schema {
public:
    Schema& integer(std::string name, long long def, long long min, long long max, std::string help,
                    IntegerValues values = IntegerValues::all);
    Schema& number(std::string name, double def, double min, double max, std::string help);
    Schema& boolean(std::string name, bool def, std::string help);
    Schema& choice(std::string name, std::string def, std::vector<std::string> choices, std::string help);
    Schema& camera(std::string name, std::string help);
    Schema& pixel(std::string name, std::string help);

    // Fills in defaults and checks every given field; unknown fields are errors.
    Params validate(const json& given) const;
    const std::vector<ParamSpec>& specs() const { return specs_; }
    const ParamSpec* find(const std::string& name) const;
    ordered_json to_json() const;

private:
    Schema& add(ParamSpec spec);
    std::vector<ParamSpec> specs_;
};

// Validated parameter values, every field present.
class Params {
public:
    Params() = default;
    explicit Params(json values) : values_(std::move(values)) {}

    long long integer(const std::string& name) const { return at(name).get<long long>(); }
    int int32(const std::string& name) const { return static_cast<int>(integer(name)); }
    double number(const std::string& name) const { return at(name).get<double>(); }
    bool boolean(const std::string& name) const { return at(name).get<bool>(); }
    std::string choice(const std::string& name) const { return at(name).get<std::string>(); }
    // The camera parameter, or `fallback` (the scene's camera) when it was not given.
    Camera camera(const std::string& name, const Camera& fallback) const;
    std::optional<ivec2> pixel(const std::string& name) const;

    const json& at(const std::string& name) const;
    const json& values() const { return values_; }

    // The parameters a stage declared it reads (and `threads`, which never changes a result), for
    // its body: reading any other is a programming error (std::logic_error naming the stage), so
    // a stage's cache key covers what it reads by construction.
    Params declared(const std::vector<std::string>& reads, const std::string& stage) const;

private:
    json values_;
    std::string stage_;  // set on a declared() view: the stage whose reads these are
};

// The parameters every method shares (DESIGN.md contract): width, height, seed, camera, max_depth,
// plus threads (which never changes an image, so no stage reads it for its cache key).
Schema common_schema(long long default_max_depth);

}  // namespace ml
