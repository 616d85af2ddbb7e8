"""Request models made from the method schemas (ml.methods()): the one source of every parameter's
name, type, default, range and help. Nothing here names a method's parameter; the server's limits
lower the ranges of the parameter names that DESIGN.md makes common to all methods."""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    TypeAdapter,
    ValidationError,
    create_model,
)

import manylights as ml

from .errors import ApiError, from_validation
from .settings import Settings

FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class Camera(BaseModel):
    """The `camera` parameter type: a pinhole camera (DESIGN.md)."""

    model_config = ConfigDict(extra="forbid")
    eye: Vec3
    target: Vec3
    up: Vec3 | None = None
    yfov_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.1, lt=179.0)] | None = None


Pixel = tuple[Annotated[StrictInt, Field(ge=0)], Annotated[StrictInt, Field(ge=0)]]


def limits(settings: Settings) -> dict[str, float]:
    """Largest values of the shared parameter names (DESIGN.md's contract names)."""
    return {
        "width": settings.max_resolution,
        "height": settings.max_resolution,
        "vpls": settings.max_vpls,
        "spp": settings.max_spp,
        "time_budget_s": settings.max_render_s,
    }


def _bound(value: Any) -> float | None:
    if value is None or isinstance(value, str):  # "inf" / "-inf": unbounded
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def effective_params(params: list[dict[str, Any]], caps: dict[str, float]) -> list[dict[str, Any]]:
    """The schema's parameters with the server's limits applied to their ranges."""
    out = []
    for spec in params:
        spec = copy.deepcopy(spec)
        cap = caps.get(spec["name"])
        if cap is not None and spec["type"] in ("integer", "number"):
            high = _bound(spec.get("max"))
            if high is None or cap < high:
                spec["schema_max"] = spec.get("max")
                spec["max"] = int(cap) if spec["type"] == "integer" else float(cap)
                if spec.get("default") is not None and spec["default"] > spec["max"]:
                    spec["default"] = spec["max"]
        out.append(spec)
    return out


def _power_of_two(value: int) -> int:
    if value < 1 or value & (value - 1):
        raise ValueError(f"must be a power of two, got {value}")
    return value


def _annotation(spec: dict[str, Any]) -> Any:
    kind = spec["type"]
    low, high = _bound(spec.get("min")), _bound(spec.get("max"))
    help_text = spec.get("help", "")
    if kind == "integer":
        field = Field(ge=None if low is None else int(low), le=None if high is None else int(high),
                      multiple_of=2 if spec.get("values") == "even" else None, description=help_text)
        if spec.get("values") == "powers_of_two":  # no JSON Schema keyword says it: the validator does
            return Annotated[StrictInt, field, AfterValidator(_power_of_two)]
        return Annotated[StrictInt, field]
    if kind == "number":
        # NaN and infinities are refused everywhere (strict JSON), even where the range is unbounded.
        return Annotated[float, Field(strict=True, allow_inf_nan=False, ge=low, le=high, description=help_text)]
    if kind == "boolean":
        return Annotated[StrictBool, Field(description=help_text)]
    if kind == "choice":
        return Annotated[Literal[tuple(spec["choices"])], Field(description=help_text)]  # type: ignore[misc]
    if kind == "camera":
        return Annotated[Camera | None, Field(description=help_text)]
    if kind == "pixel":
        return Annotated[Pixel | None, Field(description=help_text)]
    raise ValueError(f"parameter {spec['name']}: unknown type {kind!r}")


def camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.replace("_", "-").split("-") if part)


class ParamsBase(BaseModel):
    model_config = ConfigDict(extra="forbid")
    # defaults of the method schema that pass the server's limits, lowered to them (filled in when
    # a request leaves the parameter out, so that leaving it out cannot pass the limit)
    server_defaults: ClassVar[dict[str, Any]] = {}


class RequestBase(BaseModel):
    """Fields shared by a REST render and a WebSocket parameter set."""

    model_config = ConfigDict(extra="forbid")
    method: str
    scene: str
    params: ParamsBase

    def merged_params(self) -> dict[str, Any]:
        """The parameters given, with top-level width/height folded in (they must agree)."""
        given = self.params.model_dump(exclude_unset=True)
        for key in ("width", "height"):
            value = getattr(self, key, None)
            if value is None:
                continue
            if key in given and given[key] != value:
                raise ApiError(422, f"{key}: differs from params.{key}", field=key)
            given[key] = value
        return {**type(self.params).server_defaults, **given}


class RenderRequestBase(RequestBase):
    format: Literal["png", "exr", "json"] = "png"
    exposure: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-40, le=40)] = 0.0


class StreamRequestBase(RequestBase):
    type: Literal["render"] = "render"
    id: StrictInt | Annotated[StrictStr, Field(max_length=64)] | None = None
    display: Literal["png", "jpeg", "none"] = Field("png", description="encoding of the display image")
    exposure: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-40, le=40)] = 0.0
    quality: Annotated[StrictInt, Field(ge=1, le=100)] = 90
    buffers: Annotated[list[Annotated[StrictStr, Field(max_length=64)]], Field(max_length=32)] = Field(
        default_factory=list, description="internal buffers to stream with each frame")
    buffer_dtype: Literal["float16", "float32"] = "float32"
    priority: Literal["interactive", "background"] = Field(
        "interactive", description="background: queued below every interactive render and run one at a time, so "
        "that long renders (the web page's references) never hold every worker while a step waits")


class MethodCatalog:
    """The methods, their effective parameter schemas and the request models made from them."""

    def __init__(self, settings: Settings, methods: list[dict[str, Any]] | None = None) -> None:
        caps = limits(settings)
        source = methods or ml.methods()
        self.methods = [{**m, "params": effective_params(m["params"], caps)} for m in source]
        original = {m["name"]: {p["name"]: p.get("default") for p in m["params"]} for m in source}
        self.names = [m["name"] for m in self.methods]
        self.params_models: dict[str, type[ParamsBase]] = {}
        render_models, stream_models = [], []
        scene_field = (Annotated[StrictStr, Field(min_length=1, max_length=128)], settings.default_scene)
        for method in self.methods:
            name = method["name"]
            fields: dict[str, Any] = {
                spec["name"]: (_annotation(spec), Field(spec.get("default"), description=spec.get("help", "")))
                for spec in method["params"]
            }
            params_model = create_model(f"{camel(name)}Params", __base__=ParamsBase, **fields)
            params_model.__doc__ = f"Parameters of `{name}`: {method.get('summary', '')}"
            params_model.server_defaults = {spec["name"]: spec["default"] for spec in method["params"]
                                            if spec.get("default") != original[name][spec["name"]]}
            self.params_models[name] = params_model
            common: dict[str, Any] = {
                "method": (Literal[name], ...),
                "scene": scene_field,
                "params": (params_model, Field(default_factory=params_model)),
            }
            for key in ("width", "height"):  # top-level copies of the shared image size, where it exists
                if key in fields:
                    common[key] = (_annotation(next(s for s in method["params"] if s["name"] == key)) | None, None)
            render_models.append(create_model(f"{camel(name)}RenderRequest", __base__=RenderRequestBase, **common))
            stream_models.append(create_model(f"{camel(name)}StreamRequest", __base__=StreamRequestBase, **common))
        self.render_adapter: TypeAdapter[Any] = TypeAdapter(self._union(render_models))
        self.stream_adapter: TypeAdapter[Any] = TypeAdapter(self._union(stream_models))

    @staticmethod
    def _union(models: Sequence[type[BaseModel]]) -> Any:
        if len(models) == 1:
            return models[0]
        return Annotated[Union[tuple(models)], Field(discriminator="method")]  # noqa: UP007

    def find(self, name: str) -> dict[str, Any]:
        for method in self.methods:
            if method["name"] == name:
                return method
        raise ApiError(404, f"unknown method {name[:64]!r}", field="method")

    def _parse(self, adapter: TypeAdapter[Any], data: Any) -> Any:
        if not isinstance(data, dict):
            raise ApiError(422, "body: must be a JSON object", field="body")
        try:
            return adapter.validate_python(data)
        except ValidationError as error:
            raise from_validation(error, self.names) from None

    def parse_render(self, data: Any) -> RenderRequestBase:
        return self._parse(self.render_adapter, data)

    def parse_stream(self, data: Any) -> StreamRequestBase:
        return self._parse(self.stream_adapter, data)

    def json_schemas(self, ref_template: str = "#/components/schemas/{model}") -> dict[str, Any]:
        """Component schemas for the OpenAPI document: RenderRequest, StreamRequest and their parts."""
        out: dict[str, Any] = {}
        for title, adapter in (("RenderRequest", self.render_adapter), ("StreamRequest", self.stream_adapter)):
            schema = adapter.json_schema(ref_template=ref_template)
            out.update(schema.pop("$defs", {}))
            out[title] = schema
        return out
