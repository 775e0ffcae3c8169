from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class NDArray(_message.Message):
    __slots__ = ("dtype", "shape", "data")
    DTYPE_FIELD_NUMBER: _ClassVar[int]
    SHAPE_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    dtype: str
    shape: _containers.RepeatedScalarFieldContainer[int]
    data: bytes
    def __init__(self, dtype: _Optional[str] = ..., shape: _Optional[_Iterable[int]] = ..., data: _Optional[bytes] = ...) -> None: ...

class Polylines(_message.Message):
    __slots__ = ("points", "offsets", "ids", "types")
    POINTS_FIELD_NUMBER: _ClassVar[int]
    OFFSETS_FIELD_NUMBER: _ClassVar[int]
    IDS_FIELD_NUMBER: _ClassVar[int]
    TYPES_FIELD_NUMBER: _ClassVar[int]
    points: NDArray
    offsets: NDArray
    ids: _containers.RepeatedScalarFieldContainer[str]
    types: NDArray
    def __init__(self, points: _Optional[_Union[NDArray, _Mapping]] = ..., offsets: _Optional[_Union[NDArray, _Mapping]] = ..., ids: _Optional[_Iterable[str]] = ..., types: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...

class RoadMap(_message.Message):
    __slots__ = ("lanes", "lane_width", "lane_speed_limit", "lane_successors", "lane_neighbors", "lane_outlines", "road_lines", "road_edges", "areas", "stop_signs")
    LANES_FIELD_NUMBER: _ClassVar[int]
    LANE_WIDTH_FIELD_NUMBER: _ClassVar[int]
    LANE_SPEED_LIMIT_FIELD_NUMBER: _ClassVar[int]
    LANE_SUCCESSORS_FIELD_NUMBER: _ClassVar[int]
    LANE_NEIGHBORS_FIELD_NUMBER: _ClassVar[int]
    LANE_OUTLINES_FIELD_NUMBER: _ClassVar[int]
    ROAD_LINES_FIELD_NUMBER: _ClassVar[int]
    ROAD_EDGES_FIELD_NUMBER: _ClassVar[int]
    AREAS_FIELD_NUMBER: _ClassVar[int]
    STOP_SIGNS_FIELD_NUMBER: _ClassVar[int]
    lanes: Polylines
    lane_width: NDArray
    lane_speed_limit: NDArray
    lane_successors: NDArray
    lane_neighbors: NDArray
    lane_outlines: Polylines
    road_lines: Polylines
    road_edges: Polylines
    areas: Polylines
    stop_signs: NDArray
    def __init__(self, lanes: _Optional[_Union[Polylines, _Mapping]] = ..., lane_width: _Optional[_Union[NDArray, _Mapping]] = ..., lane_speed_limit: _Optional[_Union[NDArray, _Mapping]] = ..., lane_successors: _Optional[_Union[NDArray, _Mapping]] = ..., lane_neighbors: _Optional[_Union[NDArray, _Mapping]] = ..., lane_outlines: _Optional[_Union[Polylines, _Mapping]] = ..., road_lines: _Optional[_Union[Polylines, _Mapping]] = ..., road_edges: _Optional[_Union[Polylines, _Mapping]] = ..., areas: _Optional[_Union[Polylines, _Mapping]] = ..., stop_signs: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...

class TrafficLights(_message.Message):
    __slots__ = ("ids", "lane_index", "stop_point", "state")
    IDS_FIELD_NUMBER: _ClassVar[int]
    LANE_INDEX_FIELD_NUMBER: _ClassVar[int]
    STOP_POINT_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    ids: _containers.RepeatedScalarFieldContainer[str]
    lane_index: NDArray
    stop_point: NDArray
    state: NDArray
    def __init__(self, ids: _Optional[_Iterable[str]] = ..., lane_index: _Optional[_Union[NDArray, _Mapping]] = ..., stop_point: _Optional[_Union[NDArray, _Mapping]] = ..., state: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...

class Agents(_message.Message):
    __slots__ = ("ids", "type", "position", "heading", "velocity", "size", "valid")
    IDS_FIELD_NUMBER: _ClassVar[int]
    TYPE_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    HEADING_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_FIELD_NUMBER: _ClassVar[int]
    SIZE_FIELD_NUMBER: _ClassVar[int]
    VALID_FIELD_NUMBER: _ClassVar[int]
    ids: _containers.RepeatedScalarFieldContainer[str]
    type: NDArray
    position: NDArray
    heading: NDArray
    velocity: NDArray
    size: NDArray
    valid: NDArray
    def __init__(self, ids: _Optional[_Iterable[str]] = ..., type: _Optional[_Union[NDArray, _Mapping]] = ..., position: _Optional[_Union[NDArray, _Mapping]] = ..., heading: _Optional[_Union[NDArray, _Mapping]] = ..., velocity: _Optional[_Union[NDArray, _Mapping]] = ..., size: _Optional[_Union[NDArray, _Mapping]] = ..., valid: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...

class Scenario(_message.Message):
    __slots__ = ("schema_version", "id", "source", "dt", "current_index", "sdc_index", "agents", "map", "traffic_lights", "route", "objects_of_interest", "origin_x", "origin_y", "metadata")
    class MetadataEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    ID_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    DT_FIELD_NUMBER: _ClassVar[int]
    CURRENT_INDEX_FIELD_NUMBER: _ClassVar[int]
    SDC_INDEX_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    MAP_FIELD_NUMBER: _ClassVar[int]
    TRAFFIC_LIGHTS_FIELD_NUMBER: _ClassVar[int]
    ROUTE_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_OF_INTEREST_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_X_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_Y_FIELD_NUMBER: _ClassVar[int]
    METADATA_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    id: str
    source: str
    dt: float
    current_index: int
    sdc_index: int
    agents: Agents
    map: RoadMap
    traffic_lights: TrafficLights
    route: NDArray
    objects_of_interest: _containers.RepeatedScalarFieldContainer[int]
    origin_x: float
    origin_y: float
    metadata: _containers.ScalarMap[str, str]
    def __init__(self, schema_version: _Optional[int] = ..., id: _Optional[str] = ..., source: _Optional[str] = ..., dt: _Optional[float] = ..., current_index: _Optional[int] = ..., sdc_index: _Optional[int] = ..., agents: _Optional[_Union[Agents, _Mapping]] = ..., map: _Optional[_Union[RoadMap, _Mapping]] = ..., traffic_lights: _Optional[_Union[TrafficLights, _Mapping]] = ..., route: _Optional[_Union[NDArray, _Mapping]] = ..., objects_of_interest: _Optional[_Iterable[int]] = ..., origin_x: _Optional[float] = ..., origin_y: _Optional[float] = ..., metadata: _Optional[_Mapping[str, str]] = ...) -> None: ...

class Verdict(_message.Message):
    __slots__ = ("collision", "route_completion", "min_ttc", "solvable")
    COLLISION_FIELD_NUMBER: _ClassVar[int]
    ROUTE_COMPLETION_FIELD_NUMBER: _ClassVar[int]
    MIN_TTC_FIELD_NUMBER: _ClassVar[int]
    SOLVABLE_FIELD_NUMBER: _ClassVar[int]
    collision: bool
    route_completion: float
    min_ttc: float
    solvable: bool
    def __init__(self, collision: _Optional[bool] = ..., route_completion: _Optional[float] = ..., min_ttc: _Optional[float] = ..., solvable: _Optional[bool] = ...) -> None: ...

class AdversarialVariant(_message.Message):
    __slots__ = ("schema_version", "id", "base_id", "adversary_id", "start_index", "position", "heading", "velocity", "score", "verdict", "generator_version", "sequence")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    ID_FIELD_NUMBER: _ClassVar[int]
    BASE_ID_FIELD_NUMBER: _ClassVar[int]
    ADVERSARY_ID_FIELD_NUMBER: _ClassVar[int]
    START_INDEX_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    HEADING_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_FIELD_NUMBER: _ClassVar[int]
    SCORE_FIELD_NUMBER: _ClassVar[int]
    VERDICT_FIELD_NUMBER: _ClassVar[int]
    GENERATOR_VERSION_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    id: str
    base_id: str
    adversary_id: str
    start_index: int
    position: NDArray
    heading: NDArray
    velocity: NDArray
    score: float
    verdict: Verdict
    generator_version: str
    sequence: int
    def __init__(self, schema_version: _Optional[int] = ..., id: _Optional[str] = ..., base_id: _Optional[str] = ..., adversary_id: _Optional[str] = ..., start_index: _Optional[int] = ..., position: _Optional[_Union[NDArray, _Mapping]] = ..., heading: _Optional[_Union[NDArray, _Mapping]] = ..., velocity: _Optional[_Union[NDArray, _Mapping]] = ..., score: _Optional[float] = ..., verdict: _Optional[_Union[Verdict, _Mapping]] = ..., generator_version: _Optional[str] = ..., sequence: _Optional[int] = ...) -> None: ...

class Outcome(_message.Message):
    __slots__ = ("crash", "route_completion", "success", "cost", "env_steps")
    CRASH_FIELD_NUMBER: _ClassVar[int]
    ROUTE_COMPLETION_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    ENV_STEPS_FIELD_NUMBER: _ClassVar[int]
    crash: bool
    route_completion: float
    success: bool
    cost: float
    env_steps: int
    def __init__(self, crash: _Optional[bool] = ..., route_completion: _Optional[float] = ..., success: _Optional[bool] = ..., cost: _Optional[float] = ..., env_steps: _Optional[int] = ...) -> None: ...

class ArrayMap(_message.Message):
    __slots__ = ("arrays",)
    class ArraysEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: NDArray
        def __init__(self, key: _Optional[str] = ..., value: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...
    ARRAYS_FIELD_NUMBER: _ClassVar[int]
    arrays: _containers.MessageMap[str, NDArray]
    def __init__(self, arrays: _Optional[_Mapping[str, NDArray]] = ...) -> None: ...

class WeightVersion(_message.Message):
    __slots__ = ("source", "env_steps", "ids", "weights")
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    ENV_STEPS_FIELD_NUMBER: _ClassVar[int]
    IDS_FIELD_NUMBER: _ClassVar[int]
    WEIGHTS_FIELD_NUMBER: _ClassVar[int]
    source: str
    env_steps: int
    ids: _containers.RepeatedScalarFieldContainer[str]
    weights: NDArray
    def __init__(self, source: _Optional[str] = ..., env_steps: _Optional[int] = ..., ids: _Optional[_Iterable[str]] = ..., weights: _Optional[_Union[NDArray, _Mapping]] = ...) -> None: ...

class EvalJob(_message.Message):
    __slots__ = ("job_id", "base_id", "candidates", "submitted_at")
    JOB_ID_FIELD_NUMBER: _ClassVar[int]
    BASE_ID_FIELD_NUMBER: _ClassVar[int]
    CANDIDATES_FIELD_NUMBER: _ClassVar[int]
    SUBMITTED_AT_FIELD_NUMBER: _ClassVar[int]
    job_id: str
    base_id: str
    candidates: _containers.RepeatedCompositeFieldContainer[AdversarialVariant]
    submitted_at: float
    def __init__(self, job_id: _Optional[str] = ..., base_id: _Optional[str] = ..., candidates: _Optional[_Iterable[_Union[AdversarialVariant, _Mapping]]] = ..., submitted_at: _Optional[float] = ...) -> None: ...

class EvalResult(_message.Message):
    __slots__ = ("job_id", "verdicts", "worker", "seconds", "error", "attempt")
    JOB_ID_FIELD_NUMBER: _ClassVar[int]
    VERDICTS_FIELD_NUMBER: _ClassVar[int]
    WORKER_FIELD_NUMBER: _ClassVar[int]
    SECONDS_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    ATTEMPT_FIELD_NUMBER: _ClassVar[int]
    job_id: str
    verdicts: _containers.RepeatedCompositeFieldContainer[Verdict]
    worker: str
    seconds: float
    error: str
    attempt: int
    def __init__(self, job_id: _Optional[str] = ..., verdicts: _Optional[_Iterable[_Union[Verdict, _Mapping]]] = ..., worker: _Optional[str] = ..., seconds: _Optional[float] = ..., error: _Optional[str] = ..., attempt: _Optional[int] = ...) -> None: ...
