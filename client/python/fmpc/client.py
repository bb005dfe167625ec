"""fmpc.Client: the fmpc.v1 services (Historian, Models, Control, health) in a few calls.

Requests are built from plain Python values (tag → value mappings, sample tuples); responses are
the fmpc.v1 protobuf messages themselves, so their fields are exactly those of proto/fmpc/v1
(`values_by_tag` turns their TagValues lists into dicts). Every failed call raises FmpcError
with the gRPC status code and the server's message, which names the offending field, e.g.
``Control.Predict: INVALID_ARGUMENT: horizon: must be in [1, 200], got 0``.

Connection options follow the C++ client (client/connection.h): arguments first, then
FMPC_SERVER (host:port, default 127.0.0.1:50051), FMPC_TOKEN (sent as
"authorization: Bearer TOKEN") and FMPC_CA_CERT (PEM of the server's CA; turns TLS on).
A token is sent over plaintext only to a loopback address unless allow_insecure=True.
"""
from __future__ import annotations

import numbers
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Optional, Sequence, Union

import grpc
from google.protobuf import json_format

try:
    from fmpc.v1 import common_pb2, control_pb2, control_pb2_grpc
    from fmpc.v1 import historian_pb2, historian_pb2_grpc, models_pb2, models_pb2_grpc
except ModuleNotFoundError as _error:
    if not (_error.name or "").startswith("fmpc.v1"):
        raise
    raise ImportError(
        "fmpc: the generated stubs fmpc.v1 are missing; install the package "
        "(pip install ./client/python) or run `generate_stubs.py --out DIR` and put DIR on "
        "PYTHONPATH") from _error

__all__ = ["Client", "FmpcError", "values_by_tag", "DEFAULT_SERVER"]

DEFAULT_SERVER = "127.0.0.1:50051"

#: A sample: a fmpc.v1.Sample, a (tag, timestamp_us, value[, quality]) tuple, or a mapping
#: with those keys. quality is a fmpc.v1.Quality number or name ("GOOD", "QUALITY_BAD", ...).
SampleLike = Union[common_pb2.Sample, Sequence[Any], Mapping[str, Any]]
#: Per tag, one value or the values of consecutive sample periods, oldest first.
SeriesLike = Mapping[str, Union[float, Sequence[float]]]


class FmpcError(Exception):
    """A failed call: the gRPC status `code`, the server's `message` and the `method`."""

    def __init__(self, code: grpc.StatusCode, message: str, method: str = "") -> None:
        self.code = code
        self.message = message
        self.method = method
        prefix = f"{method}: " if method else ""
        super().__init__(f"{prefix}{code.name}: {message}")


def values_by_tag(entries: Iterable[Any]) -> dict[str, Any]:
    """{tag: [values]} of TagValues entries, or {tag: value} of TagValue entries."""
    out: dict[str, Any] = {}
    for entry in entries:
        if isinstance(entry, common_pb2.TagValues):
            out[entry.tag] = list(entry.values)
        else:
            out[entry.tag] = entry.value
    return out


class Client:
    """A channel to fmpc-server with the bearer token; thread-safe, like the gRPC stubs.

    Args:
        server: host:port (default $FMPC_SERVER, else 127.0.0.1:50051).
        token: bearer token (default $FMPC_TOKEN; none for a server with authentication off).
        ca_cert: PEM file of the CA that signed the server certificate (default $FMPC_CA_CERT);
            giving one turns TLS on.
        timeout: deadline of every call in seconds unless the call passes its own; None = none.
        tls: TLS with the system roots when no CA file is given.
        tls_server_name: name checked in the server certificate instead of the host (tests).
        allow_insecure: send the token in plaintext beyond loopback (never in production).
        max_message_bytes: send and receive limit of the channel.

    Raises:
        ValueError: unreadable CA file, or a token over plaintext to a non-loopback address.
    """

    def __init__(self, server: Optional[str] = None, token: Optional[str] = None,
                 ca_cert: Optional[str] = None, timeout: Optional[float] = 30.0, *,
                 tls: bool = False, tls_server_name: Optional[str] = None,
                 allow_insecure: bool = False, max_message_bytes: int = 64 * 1024 * 1024) -> None:
        self.server = server or os.environ.get("FMPC_SERVER") or DEFAULT_SERVER
        self.token = token or os.environ.get("FMPC_TOKEN") or ""
        ca_cert = ca_cert or os.environ.get("FMPC_CA_CERT") or None
        self.timeout = timeout
        options: list[tuple[str, Any]] = [("grpc.max_receive_message_length", max_message_bytes),
                                          ("grpc.max_send_message_length", max_message_bytes)]
        if tls or ca_cert:
            root = None
            if ca_cert:
                try:
                    root = Path(ca_cert).read_bytes()
                except OSError as error:
                    raise ValueError(
                        f"ca_cert: cannot read '{ca_cert}': {error.strerror}") from None
            if tls_server_name:
                options.append(("grpc.ssl_target_name_override", tls_server_name))
            credentials = grpc.ssl_channel_credentials(root_certificates=root)
            self._channel = grpc.secure_channel(self.server, credentials, options)
        else:
            if self.token and not allow_insecure and not _looks_loopback(self.server):
                raise ValueError(f"server: refusing to send a token in plaintext to "
                                 f"'{self.server}'; use ca_cert/tls or allow_insecure=True")
            self._channel = grpc.insecure_channel(self.server, options)
        self.metadata: tuple[tuple[str, str], ...] = (
            (("authorization", f"Bearer {self.token}"),) if self.token else ())
        # The generated stubs, for calls the wrapper does not cover (pass metadata=self.metadata).
        self.historian = historian_pb2_grpc.HistorianStub(self._channel)
        self.models = models_pb2_grpc.ModelsStub(self._channel)
        self.control = control_pb2_grpc.ControlStub(self._channel)
        self._health_check = self._channel.unary_unary(
            "/grpc.health.v1.Health/Check", request_serializer=_encode_health_request,
            response_deserializer=_decode_health_response)

    def close(self) -> None:
        """Closes the channel; calls in flight are cancelled."""
        self._channel.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # Historian ---------------------------------------------------------------------------

    def ingest(self, samples: Optional[Iterable[SampleLike]] = None, *,
               batches: Optional[Iterable[historian_pb2.IngestBatch]] = None,
               batch_size: int = 10_000, keep_first: bool = False,
               timeout: Optional[float] = None) -> historian_pb2.IngestResponse:
        """Stores samples on one Historian.Ingest stream; returns the counts.

        Give either `samples` (any iterable, sent lazily in batches of `batch_size`; duplicates
        replace stored samples unless `keep_first`) or ready `batches`. Invalid samples are not
        call errors: see `rejected` and `errors` of the response.
        """
        if samples is not None and batches is not None:
            raise ValueError("ingest: give samples or batches, not both")
        if not 1 <= batch_size <= 100_000:
            raise ValueError(f"batch_size: must be in [1, 100000], got {batch_size}")
        if batches is None:
            policy = (historian_pb2.DUPLICATE_POLICY_KEEP_FIRST if keep_first
                      else historian_pb2.DUPLICATE_POLICY_REPLACE)
            batches = _batches(() if samples is None else samples, batch_size, policy)
        # An exception while making the requests cancels the stream; raise it, not CANCELLED.
        failure: list[BaseException] = []

        def requests() -> Iterator[historian_pb2.IngestBatch]:
            try:
                yield from batches
            except Exception as error:
                failure.append(error)
                raise

        try:
            return self.historian.Ingest(requests(), timeout=self._timeout(timeout),
                                         metadata=self.metadata)
        except grpc.RpcError as error:
            if failure:
                raise failure[0] from None
            raise _fmpc_error(error, "Historian.Ingest") from None

    def query(self, tags: Union[str, Sequence[str]], from_us: int = 0, to_us: int = 0,
              limit: int = 0, *, newest_first: bool = False, exclude_bad: bool = False,
              timeout: Optional[float] = None) -> historian_pb2.QueryResponse:
        """Stored points of `tags` in [from_us, to_us) (to_us 0 = no bound), one series per tag
        in request order; at most `limit` per tag (0 = server default), `newest_first` reads
        the latest ones (TagSeries.truncated says more exist)."""
        request = historian_pb2.QueryRequest(
            tags=[tags] if isinstance(tags, str) else list(tags), from_us=from_us, to_us=to_us,
            limit=limit, exclude_bad=exclude_bad,
            order=(historian_pb2.QUERY_ORDER_DESCENDING if newest_first
                   else historian_pb2.QUERY_ORDER_ASCENDING))
        return self._call("Historian.Query", self.historian.Query, request, timeout)

    def list_tags(self, prefix: str = "", *,
                  timeout: Optional[float] = None) -> list[historian_pb2.TagInfo]:
        """The historian's tags whose name starts with `prefix`, sorted by name."""
        request = historian_pb2.ListTagsRequest(prefix=prefix)
        return list(self._call("Historian.ListTags", self.historian.ListTags, request,
                               timeout).tags)

    # Models ------------------------------------------------------------------------------

    def create_model(self, spec: Union[models_pb2.ModelSpec, Mapping[str, Any]], *,
                     timeout: Optional[float] = None) -> models_pb2.Model:
        """Stores a new model; returns it with the server defaults filled in.

        `spec` is a ModelSpec or a dict in its protobuf JSON mapping (the proto's field names,
        enums by name), as in the `fmpc model create --spec` files.
        """
        request = models_pb2.CreateModelRequest(spec=_parse(spec, models_pb2.ModelSpec, "spec"))
        return self._call("Models.CreateModel", self.models.CreateModel, request, timeout)

    def get_model(self, name: str, *, timeout: Optional[float] = None) -> models_pb2.Model:
        """The model `name` (NOT_FOUND if absent)."""
        return self._call("Models.GetModel", self.models.GetModel,
                          models_pb2.GetModelRequest(name=name), timeout)

    def list_models(self, *, timeout: Optional[float] = None) -> list[models_pb2.Model]:
        """Every model, sorted by name."""
        return list(self._call("Models.ListModels", self.models.ListModels,
                               models_pb2.ListModelsRequest(), timeout).models)

    def delete_model(self, name: str, *, timeout: Optional[float] = None) -> int:
        """Deletes the model and its rule sets; returns the number of rule sets deleted."""
        return self._call("Models.DeleteModel", self.models.DeleteModel,
                          models_pb2.DeleteModelRequest(name=name), timeout).rule_sets_deleted

    def rebuild(self, model: str,
                on_progress: Optional[Callable[[models_pb2.RebuildProgress], None]] = None, *,
                from_us: int = 0, to_us: int = 0, mode_override: Union[int, str] = 0,
                skip_activation: bool = False, force_activation: bool = False,
                timeout: Optional[float] = None) -> models_pb2.BuildStatistics:
        """Builds a new rule-set version from the historian range [from_us, to_us) (to_us 0 =
        up to the newest sample) and returns its statistics with the validation report.

        `on_progress` receives every RebuildProgress (phase, fraction, message) as it arrives;
        an exception from it cancels the build (nothing is written) and propagates.
        `mode_override` is a SimilarityMode number or name ("OUTPUTS", "JOINT").
        `force_activation` activates the version even if the validation gate refuses it.
        """
        request = models_pb2.RebuildRuleSetRequest(
            model=model, from_us=from_us, to_us=to_us, skip_activation=skip_activation,
            force_activation=force_activation,
            mode_override=_enum(models_pb2.SimilarityMode, mode_override, "SIMILARITY_MODE_"))
        events = self.models.RebuildRuleSet(request, timeout=self._timeout(timeout),
                                            metadata=self.metadata)
        done: Optional[models_pb2.BuildStatistics] = None
        try:
            for event in events:
                if event.HasField("progress"):
                    if on_progress is not None:
                        on_progress(event.progress)
                elif event.HasField("done"):
                    done = event.done
        except grpc.RpcError as error:
            raise _fmpc_error(error, "Models.RebuildRuleSet") from None
        except BaseException:
            events.cancel()
            raise
        if done is None:
            raise FmpcError(grpc.StatusCode.INTERNAL, "stream ended without a done event",
                            "Models.RebuildRuleSet")
        return done

    def list_rule_sets(self, model: str, *,
                       timeout: Optional[float] = None) -> models_pb2.ListRuleSetsResponse:
        """Every stored version of `model`, newest first, and the active version."""
        return self._call("Models.ListRuleSets", self.models.ListRuleSets,
                          models_pb2.ListRuleSetsRequest(model=model), timeout)

    def activate_rule_set(self, model: str, version: int, *,
                          timeout: Optional[float] = None) -> models_pb2.ActivationResponse:
        """Makes `version` the active rule set of `model`."""
        return self._call("Models.ActivateRuleSet", self.models.ActivateRuleSet,
                          models_pb2.ActivateRuleSetRequest(model=model, version=version),
                          timeout)

    def rollback_rule_set(self, model: str, *,
                          timeout: Optional[float] = None) -> models_pb2.ActivationResponse:
        """Undoes the latest activation of `model`."""
        return self._call("Models.RollbackRuleSet", self.models.RollbackRuleSet,
                          models_pb2.RollbackRuleSetRequest(model=model), timeout)

    # Control -----------------------------------------------------------------------------

    def predict(self, model: str, horizon: int, planned_inputs: SeriesLike, *,
                window: Union[common_pb2.Window, SeriesLike, None] = None,
                rule_set_version: int = 0,
                timeout: Optional[float] = None) -> control_pb2.PredictResponse:
        """Predicts the outputs over `horizon` sample periods.

        Args:
            planned_inputs: per input tag u_k … u_{k+N'-1} (a single value = constant input;
                the last value is held to the end of the horizon).
            window: the recent past instead of the historian's: per output n+1 values
                y_{k-n} … y_k, per input m values u_{k-m} … u_{k-1} (or a fmpc.v1.Window).
            rule_set_version: 0 = the active one.

        Returns:
            PredictResponse: predicted_outputs (ŷ_{k+1} … per output), coverage, extrapolated,
            out_of_range_steps, rule_set_version, window_end_timestamp_us.
        """
        request = control_pb2.PredictRequest(
            model=model, horizon=horizon, rule_set_version=rule_set_version,
            planned_inputs=_tag_values(planned_inputs, "planned_inputs"))
        if window is not None:
            request.window.CopyFrom(_window(window))
        return self._call("Control.Predict", self.control.Predict, request, timeout)

    def move(self, model: str, set_points: Optional[Mapping[str, float]] = None, *,
             set_point_trajectory: Optional[SeriesLike] = None,
             window: Union[common_pb2.Window, SeriesLike, None] = None,
             overrides: Union[control_pb2.NmpcOverrides, Mapping[str, Any], None] = None,
             rule_set_version: int = 0,
             timeout: Optional[float] = None) -> control_pb2.OptimizeMoveResponse:
        """Solves the NMPC and returns the move u_k to apply now (Control.OptimizeMove).

        Args:
            set_points: one y_s per output tag; or instead
            set_point_trajectory: per output tag y_s at k+1 … k+N' (the last one held).
            window: as for predict.
            overrides: per-call NmpcOverrides, or a dict in its JSON mapping, e.g.
                {"prediction_horizon": 5, "input_limits": [{"tag": "u", "du_max": 0.05}]}.

        Returns:
            OptimizeMoveResponse: move, plan, predicted_outputs, summary (status, rung,
            iterations, message, ...), estimated_disturbance, range_guard_held, ...
        """
        request = control_pb2.OptimizeMoveRequest(model=model, rule_set_version=rule_set_version)
        if set_points is not None:
            for tag, value in set_points.items():
                request.set_points.add(tag=tag, value=_number(value, f"set_points['{tag}']"))
        if set_point_trajectory is not None:
            request.set_point_trajectory.extend(
                _tag_values(set_point_trajectory, "set_point_trajectory"))
        if window is not None:
            request.window.CopyFrom(_window(window))
        if overrides is not None:
            request.overrides.CopyFrom(_parse(overrides, control_pb2.NmpcOverrides, "overrides"))
        return self._call("Control.OptimizeMove", self.control.OptimizeMove, request, timeout)

    # Health ------------------------------------------------------------------------------

    def health(self, service: str = "", *, timeout: Optional[float] = None) -> str:
        """grpc.health.v1 Check: "SERVING", or "NOT_SERVING" while models load or the server
        drains (also "UNKNOWN", "SERVICE_UNKNOWN")."""
        return self._call("Health.Check", self._health_check, service, timeout)

    # Internals ---------------------------------------------------------------------------

    def _timeout(self, timeout: Optional[float]) -> Optional[float]:
        return self.timeout if timeout is None else timeout

    def _call(self, method: str, rpc: Any, request: Any, timeout: Optional[float]) -> Any:
        try:
            return rpc(request, timeout=self._timeout(timeout), metadata=self.metadata)
        except grpc.RpcError as error:
            raise _fmpc_error(error, method) from None


def _fmpc_error(error: grpc.RpcError, method: str) -> FmpcError:
    # The errors grpc raises for calls are also grpc.Call objects with code() and details().
    code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
    details = error.details() if hasattr(error, "details") else str(error)
    return FmpcError(code, details or "", method)


def _looks_loopback(target: str) -> bool:
    """Mirrors client/connection.cc: loopback spellings a token may be sent to in plaintext."""
    host = target
    for prefix in ("dns:///", "ipv4:", "ipv6:"):
        if host.startswith(prefix):
            host = host[len(prefix):]
    if host.startswith("unix:"):
        return True
    if host.startswith("["):
        host = host[1:host.find("]")]
    elif ":" in host:
        host = host[:host.rfind(":")]
    host = host.lower()
    return host == "localhost" or host.startswith("127.") or host == "::1"


def _number(value: Any, what: str) -> float:
    if not isinstance(value, numbers.Real):
        raise TypeError(f"{what}: expected a number, got {type(value).__name__}")
    return float(value)


def _tag_values(series: SeriesLike, what: str) -> list[common_pb2.TagValues]:
    out = []
    for tag, values in series.items():
        if isinstance(values, numbers.Real):
            values = [values]
        out.append(common_pb2.TagValues(
            tag=tag, values=[_number(v, f"{what}['{tag}']") for v in values]))
    return out


def _window(window: Union[common_pb2.Window, SeriesLike]) -> common_pb2.Window:
    if isinstance(window, common_pb2.Window):
        return window
    return common_pb2.Window(series=_tag_values(window, "window"))


def _parse(value: Any, message_type: Any, what: str) -> Any:
    if isinstance(value, message_type):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"{what}: expected a {message_type.DESCRIPTOR.full_name} or a dict, "
                        f"got {type(value).__name__}")
    try:
        return json_format.ParseDict(value, message_type())
    except json_format.ParseError as error:
        raise ValueError(f"{what}: {error}") from None


def _enum(enum_type: Any, value: Union[int, str], prefix: str) -> int:
    if isinstance(value, str):
        name = value.upper()
        return enum_type.Value(name if name.startswith(prefix) else prefix + name)
    return int(value)


def _batches(samples: Iterable[SampleLike], size: int,
             policy: int) -> Iterator[historian_pb2.IngestBatch]:
    batch = historian_pb2.IngestBatch(duplicate_policy=policy)
    for sample in samples:
        if isinstance(sample, common_pb2.Sample):
            batch.samples.append(sample)
        else:
            if isinstance(sample, Mapping):
                tag, timestamp_us = sample["tag"], sample["timestamp_us"]
                value, quality = sample["value"], sample.get("quality", 0)
            else:
                tag, timestamp_us, value, *rest = sample
                quality = rest[0] if rest else 0
            batch.samples.add(tag=tag, timestamp_us=int(timestamp_us), value=float(value),
                              quality=_enum(common_pb2.Quality, quality, "QUALITY_"))
        if len(batch.samples) >= size:
            yield batch
            batch = historian_pb2.IngestBatch(duplicate_policy=policy)
    if len(batch.samples) > 0:
        yield batch


# grpc.health.v1 by hand (two one-field messages), so that this package does not define
# grpc.health.v1 types that would clash with grpcio-health-checking in the same process.
_SERVING_STATUS = ("UNKNOWN", "SERVING", "NOT_SERVING", "SERVICE_UNKNOWN")


def _encode_health_request(service: str) -> bytes:
    data = service.encode()
    if not data:
        return b""
    length, size = bytearray(), len(data)
    while True:
        length.append((size & 0x7F) | (0x80 if size > 0x7F else 0))
        size >>= 7
        if not size:
            break
    return b"\x0a" + bytes(length) + data  # field 1, length-delimited


def _decode_health_response(data: bytes) -> str:
    # HealthCheckResponse{ServingStatus status = 1}: a single varint field (0 = absent).
    status = 0
    if data[:1] == b"\x08":
        shift = 0
        for byte in data[1:]:
            status |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                break
    return _SERVING_STATUS[status] if status < len(_SERVING_STATUS) else f"STATUS_{status}"
