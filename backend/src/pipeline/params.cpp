#include "pipeline/params.h"

#include <cmath>

#include "core/ray.h"

namespace ml {
namespace {

const char* type_name(ParamType type) {
    switch (type) {
        case ParamType::integer: return "integer";
        case ParamType::number: return "number";
        case ParamType::boolean: return "boolean";
        case ParamType::choice: return "choice";
        case ParamType::camera: return "camera";
        case ParamType::pixel: return "pixel";
    }
    return "?";
}

bool is_finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

void check_range(const ParamSpec& spec, double value) {
    if ((spec.min && value < *spec.min) || (spec.max && value > *spec.max)) {
        throw ParamError(spec.name, "must be in [" + json(*spec.min).dump() + ", " + json(*spec.max).dump() +
                                        "], got " + json(value).dump());
    }
}

vec3 vec3_field(const std::string& name, const json& object, const char* key) {
    if (!object.contains(key)) throw ParamError(name + "." + key, "is required");
    const json& v = object.at(key);
    if (!v.is_array() || v.size() != 3 || !is_finite_number(v[0]) || !is_finite_number(v[1]) || !is_finite_number(v[2]))
        throw ParamError(name + "." + key, "must be an array of 3 finite numbers");
    const vec3 out(v[0].get<float>(), v[1].get<float>(), v[2].get<float>());
    if (!in_coordinate_range(out))  // rays from beyond it crash Embree (scene/scene.h)
        throw ParamError(name + "." + key, "must have coordinates within +-1e15");
    return out;
}

json check_value(const ParamSpec& spec, const json& v) {
    switch (spec.type) {
        case ParamType::integer: {
            const double d = v.is_number() && !v.is_boolean() ? v.get<double>() : NAN;
            if (!std::isfinite(d) || d != std::floor(d)) throw ParamError(spec.name, "must be an integer");
            check_range(spec, d);
            const long long i = static_cast<long long>(d);
            if (spec.values == IntegerValues::even && i % 2 != 0)
                throw ParamError(spec.name, "must be even, got " + std::to_string(i));
            if (spec.values == IntegerValues::powers_of_two && (i < 1 || (i & (i - 1)) != 0))
                throw ParamError(spec.name, "must be a power of two, got " + std::to_string(i));
            return json(i);
        }
        case ParamType::number: {
            if (v.is_boolean() || !v.is_number()) throw ParamError(spec.name, "must be a number");
            const double d = v.get<double>();
            // Infinity is allowed only where the range reaches it (e.g. "clamp = inf": no clamping).
            if (std::isnan(d)) throw ParamError(spec.name, "must not be NaN");
            check_range(spec, d);
            return json(d);
        }
        case ParamType::boolean:
            if (!v.is_boolean()) throw ParamError(spec.name, "must be true or false");
            return v;
        case ParamType::choice: {
            if (!v.is_string()) throw ParamError(spec.name, "must be a string");
            for (const auto& c : spec.choices)
                if (c == v.get<std::string>()) return v;
            std::string list;
            for (const auto& c : spec.choices) list += (list.empty() ? "" : ", ") + c;
            throw ParamError(spec.name, "must be one of " + list + ", got \"" + v.get<std::string>() + "\"");
        }
        case ParamType::camera: {
            if (v.is_null()) return v;
            if (!v.is_object()) throw ParamError(spec.name, "must be an object {eye, target, up, yfov_deg}");
            for (const auto& [key, _] : v.items())
                if (key != "eye" && key != "target" && key != "up" && key != "yfov_deg")
                    throw ParamError(spec.name + "." + key, "unknown field");
            const vec3 eye = vec3_field(spec.name, v, "eye"), target = vec3_field(spec.name, v, "target");
            const vec3 up = v.contains("up") ? vec3_field(spec.name, v, "up") : vec3(0, 1, 0);
            const json fov_value = v.contains("yfov_deg") ? v.at("yfov_deg") : json(45.0);
            const double fov = is_finite_number(fov_value) ? fov_value.get<double>() : -1.0;
            if (!(fov > 0.1 && fov < 179.0)) throw ParamError(spec.name + ".yfov_deg", "must be a number in (0.1, 179)");
            if (glm::length(target - eye) == 0.0f) throw ParamError(spec.name, "eye and target coincide");
            if (glm::length(glm::cross(target - eye, up)) == 0.0f)
                throw ParamError(spec.name + ".up", "is parallel to the view direction");
            return json{{"eye", {eye.x, eye.y, eye.z}}, {"target", {target.x, target.y, target.z}},
                        {"up", {up.x, up.y, up.z}}, {"yfov_deg", fov}};
        }
        case ParamType::pixel: {
            if (v.is_null()) return v;
            if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() || !v[1].is_number_integer())
                throw ParamError(spec.name, "must be [x, y] integers or null");
            return v;
        }
    }
    throw ParamError(spec.name, "has an unknown type");
}

}  // namespace

Schema& Schema::add(ParamSpec spec) {
    for (auto& s : specs_)
        if (s.name == spec.name) {
            s = std::move(spec);  // a method may override a common parameter's default or range
            return *this;
        }
    specs_.push_back(std::move(spec));
    return *this;
}

Schema& Schema::integer(std::string name, long long def, long long min, long long max, std::string help,
                        IntegerValues values) {
    return add({std::move(name), ParamType::integer, def, double(min), double(max), {}, std::move(help), values});
}
Schema& Schema::number(std::string name, double def, double min, double max, std::string help) {
    return add({std::move(name), ParamType::number, def, min, max, {}, std::move(help)});
}
Schema& Schema::boolean(std::string name, bool def, std::string help) {
    return add({std::move(name), ParamType::boolean, def, {}, {}, {}, std::move(help)});
}
Schema& Schema::choice(std::string name, std::string def, std::vector<std::string> choices, std::string help) {
    return add({std::move(name), ParamType::choice, std::move(def), {}, {}, std::move(choices), std::move(help)});
}
Schema& Schema::camera(std::string name, std::string help) {
    return add({std::move(name), ParamType::camera, nullptr, {}, {}, {}, std::move(help)});
}
Schema& Schema::pixel(std::string name, std::string help) {
    return add({std::move(name), ParamType::pixel, nullptr, {}, {}, {}, std::move(help)});
}

const ParamSpec* Schema::find(const std::string& name) const {
    for (const auto& s : specs_)
        if (s.name == name) return &s;
    return nullptr;
}

Params Schema::validate(const json& given) const {
    if (!given.is_null() && !given.is_object()) throw ParamError("params", "must be an object");
    json values = json::object();
    if (given.is_object())
        for (const auto& [key, value] : given.items()) {
            const ParamSpec* spec = find(key);
            if (!spec) throw ParamError(key, "unknown parameter");
            values[key] = check_value(*spec, value);
        }
    for (const auto& spec : specs_)
        if (!values.contains(spec.name)) values[spec.name] = spec.default_value;
    // A pixel parameter names a pixel of the image.
    for (const auto& spec : specs_) {
        const json& v = values[spec.name];
        if (spec.type != ParamType::pixel || v.is_null() || !values.contains("width") || !values.contains("height")) continue;
        const long long w = values["width"].get<long long>(), h = values["height"].get<long long>();
        const long long x = v[0].get<long long>(), y = v[1].get<long long>();
        if (x < 0 || y < 0 || x >= w || y >= h)
            throw ParamError(spec.name, "[" + std::to_string(x) + ", " + std::to_string(y) + "] is not a pixel of the " +
                                            std::to_string(w) + " x " + std::to_string(h) + " image");
    }
    return Params(std::move(values));
}

ordered_json Schema::to_json() const {
    ordered_json out = ordered_json::array();
    for (const auto& s : specs_) {
        ordered_json p;
        p["name"] = s.name;
        p["type"] = type_name(s.type);
        p["default"] = s.default_value;
        if (s.min) p["min"] = std::isinf(*s.min) ? ordered_json("-inf") : ordered_json(*s.min);
        if (s.max) p["max"] = std::isinf(*s.max) ? ordered_json("inf") : ordered_json(*s.max);
        if (!s.choices.empty()) p["choices"] = s.choices;
        if (s.values == IntegerValues::even) p["values"] = "even";
        if (s.values == IntegerValues::powers_of_two) p["values"] = "powers_of_two";
        p["help"] = s.help;
        out.push_back(std::move(p));
    }
    return out;
}

const json& Params::at(const std::string& name) const {
    auto it = values_.find(name);
    if (it == values_.end()) {
        if (!stage_.empty())
            throw std::logic_error("stage \"" + stage_ + "\" reads the parameter \"" + name +
                                   "\" without declaring it: its cache key would not cover it");
        throw ParamError(name, "is not a parameter of this method");
    }
    return *it;
}

Params Params::declared(const std::vector<std::string>& reads, const std::string& stage) const {
    Params view;
    view.values_ = json::object();
    view.stage_ = stage;
    for (const std::string& name : reads) view.values_[name] = at(name);
    if (auto it = values_.find("threads"); it != values_.end()) view.values_["threads"] = *it;
    return view;
}

Camera Params::camera(const std::string& name, const Camera& fallback) const {
    const json& v = at(name);
    if (v.is_null()) return fallback;
    auto vec = [&](const char* key) {
        const json& a = v.at(key);
        return vec3(a[0].get<float>(), a[1].get<float>(), a[2].get<float>());
    };
    return {vec("eye"), vec("target"), vec("up"), v.at("yfov_deg").get<float>()};
}

std::optional<ivec2> Params::pixel(const std::string& name) const {
    const json& v = at(name);
    if (v.is_null()) return std::nullopt;
    return ivec2(v[0].get<int>(), v[1].get<int>());
}

Schema common_schema(long long default_max_depth) {
    Schema s;
    s.integer("width", 256, 1, 8192, "image width in pixels")
        .integer("height", 256, 1, 8192, "image height in pixels")
        .integer("seed", 0, 0, 4294967295LL, "random seed; the same seed gives the same image")
        .camera("camera", "{eye, target, up, yfov_deg}; default: the scene's first camera")
        .integer("max_depth", default_max_depth, 1, 100000,
                 "longest path in segments (Mitsuba's convention): 1 = emitters seen directly, 2 = direct light")
        .integer("threads", 0, 0, 256, "render threads (0 = all cores); never changes the image");
    return s;
}

}  // namespace ml
