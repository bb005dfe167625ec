"""End-to-end tests of the Python client against a real fmpc-server (ctest PythonClient.EndToEnd).

Each class starts $FMPC_SERVER_BINARY on a fresh SQLite file in a temporary directory, on a
kernel-chosen loopback port read from its "event=serving port=N" log line, and stops it with
SIGTERM (exit code 0 expected). No mocks: the data is the first-order plant of
tests/server/test_server.h (y_{k+1} = 0.9 y_k + 0.8 u_k, Ts 1 s, n = m = 1).

    PYTHONPATH=STUBS:client/python FMPC_SERVER_BINARY=build/server/fmpc-server \
        /usr/bin/python3 -m unittest -v test_end_to_end      # from client/python/tests

STUBS is the --out directory of generate_stubs.py. Exits 77 (ctest: skipped) when this Python
has no grpc / protobuf.
"""
from __future__ import annotations

import sys

try:
    import grpc
    import google.protobuf  # noqa: F401
except ImportError as _error:
    print(f"PythonClient.EndToEnd skipped: {sys.executable} cannot import grpc/protobuf "
          f"({_error}); install python3-grpcio python3-protobuf (deploy/install-deps.sh)",
          file=sys.stderr)
    sys.exit(77)

import importlib.util
import math
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import unittest
from pathlib import Path
from typing import Optional
from unittest import mock

import fmpc
from fmpc.v1 import common_pb2, control_pb2, models_pb2

SOURCE_DIR = Path(__file__).resolve().parents[1]  # client/python
PROTO_DIR = SOURCE_DIR.parents[1] / "proto"
HISTORIAN_TOKEN = "historian-token-0123456789"
OPERATOR_TOKEN = "operator-token-0123456789"
ADMIN_TOKEN = "admin-token-0123456789abcd"
TOKENS_CONFIG = f"""
[[tokens]]
name = "dcs"
token = "{HISTORIAN_TOKEN}"
role = "historian"

[[tokens]]
name = "console"
token = "{OPERATOR_TOKEN}"
role = "operator"

[[tokens]]
name = "root"
token = "{ADMIN_TOKEN}"
role = "admin"
"""
SAMPLES = 400
PHASES = [models_pb2.REBUILD_PHASE_LOADING, models_pb2.REBUILD_PHASE_RESAMPLING,
          models_pb2.REBUILD_PHASE_RULES, models_pb2.REBUILD_PHASE_FRACTAL,
          models_pb2.REBUILD_PHASE_VALIDATING, models_pb2.REBUILD_PHASE_STORING]


def setUpModule() -> None:
    # The tests choose server and token themselves; a developer's environment must not leak in.
    for name in ("FMPC_SERVER", "FMPC_TOKEN", "FMPC_CA_CERT"):
        os.environ.pop(name, None)


def plant_data(samples: int) -> list[tuple[str, int, float]]:
    """FirstOrderPlantData of tests/server/test_server.h: (tag, timestamp_us, value), y and u
    per second; u is a pseudo-random level in [0.2, 0.8] changed every 5 samples."""
    out = []
    y, state, u = 2.0, 12345, 0.5
    for k in range(samples):
        if k % 5 == 0:
            state = (state * 1103515245 + 12345) & 0xFFFFFFFF
            u = 0.2 + 0.6 * ((state >> 16) & 0xFF) / 255.0
        out += [("y", k * 1_000_000, y), ("u", k * 1_000_000, u)]
        y = 0.9 * y + 0.8 * u
    return out


def plant_response(y0: float, inputs: list[float], steps: int) -> list[float]:
    """The true y_{k+1} … y_{k+steps} from y_k = y0 (the last input held)."""
    out, y = [], y0
    for j in range(steps):
        y = 0.9 * y + 0.8 * inputs[min(j, len(inputs) - 1)]
        out.append(y)
    return out


def plant_spec(name: str) -> dict:
    """FirstOrderModel of tests/server/test_server.h, as the dict create_model takes."""
    return {"name": name, "sample_period_s": 1.0, "output_order": 1, "input_order": 1,
            "outputs": [{"tag": "y", "range_lo": 0.0, "range_hi": 10.0}],
            "inputs": [{"tag": "u", "range_lo": 0.0, "range_hi": 1.0}]}


class ServerProcess:
    """fmpc-server as a child process on `directory`/fmpc.db, output in `directory`/server.log."""

    def __init__(self, directory: Path, config: Optional[str] = None) -> None:
        self.directory = directory
        self.binary = os.environ.get("FMPC_SERVER_BINARY", "")
        self.config = config
        self.process: Optional[subprocess.Popen] = None
        self.port = 0

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def log(self) -> str:
        path = self.directory / "server.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def start(self, timeout: float = 30.0) -> str:
        """Starts the server; returns its address once it logs event=serving."""
        if not self.binary or not os.access(self.binary, os.X_OK):
            raise AssertionError(f"FMPC_SERVER_BINARY must name the fmpc-server binary, got "
                                 f"'{self.binary}'")
        command = [self.binary, "--db", str(self.directory / "fmpc.db"),
                   "--listen", "127.0.0.1:0", "--log-level", "info"]
        if self.config is not None:
            config = self.directory / "fmpc-server.toml"
            config.write_text(self.config)
            config.chmod(0o600)
            command += ["--config", str(config)]
        log_offset = len(self.log())
        with open(self.directory / "server.log", "ab") as log:
            self.process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)
        give_up = time.monotonic() + timeout
        while time.monotonic() < give_up:
            match = re.search(r"event=serving port=(\d+)", self.log()[log_offset:])
            if match:
                self.port = int(match.group(1))
                return self.address
            if self.process.poll() is not None:
                break
            time.sleep(0.01)
        self.kill()
        raise AssertionError(f"fmpc-server did not start; log:\n{self.log()[log_offset:]}")

    def stop(self, timeout: float = 60.0) -> int:
        """SIGTERM, then waits; returns the exit code (SIGKILL and -9 after `timeout`)."""
        if self.process is None:
            return 0
        self.process.send_signal(signal.SIGTERM)
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return -9
        self.process = None
        return code

    def kill(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self.process = None


class EndToEnd(unittest.TestCase):
    """Ingest → create model → rebuild → predict / move / query through fmpc.Client, with the
    server's bearer tokens (historian, operator, admin)."""

    @classmethod
    def setUpClass(cls) -> None:
        cls.tmp = tempfile.TemporaryDirectory(prefix="fmpc-python-")
        cls.server = ServerProcess(Path(cls.tmp.name), TOKENS_CONFIG)
        try:
            address = cls.server.start()
            cls.historian = fmpc.Client(address, HISTORIAN_TOKEN)
            cls.operator = fmpc.Client(address, OPERATOR_TOKEN)
            cls.admin = fmpc.Client(address, ADMIN_TOKEN)
            cls.data = plant_data(SAMPLES)
            cls.ingested = cls.historian.ingest(iter(cls.data), batch_size=300)
            cls.created = cls.admin.create_model(plant_spec("plant"))
            cls.progress: list[models_pb2.RebuildProgress] = []
            # The plant is linear: the ARX baseline fits it exactly, so force past the gate.
            cls.built = cls.admin.rebuild("plant", cls.progress.append, force_activation=True)
        except BaseException:
            cls.server.kill()
            cls.tmp.cleanup()
            raise

    @classmethod
    def tearDownClass(cls) -> None:
        for client in ("historian", "operator", "admin"):
            if hasattr(cls, client):
                getattr(cls, client).close()
        code = cls.server.stop()
        log = cls.server.log()
        cls.tmp.cleanup()
        if code != 0:
            raise AssertionError(f"fmpc-server exited {code} on SIGTERM; log:\n{log}")

    def last(self, tag: str) -> float:
        return [v for t, _, v in self.data if t == tag][-1]

    def assert_fmpc_error(self, call, code: grpc.StatusCode, field: str) -> fmpc.FmpcError:
        with self.assertRaises(fmpc.FmpcError) as caught:
            call()
        error = caught.exception
        self.assertEqual(error.code, code, str(error))
        self.assertTrue(error.message.startswith(field), f"'{field}' does not lead: {error}")
        self.assertIn(code.name, str(error))
        return error

    def test_health(self) -> None:
        self.assertEqual(self.operator.health(), "SERVING")
        with fmpc.Client(self.server.address) as anonymous:  # health needs no token
            self.assertEqual(anonymous.health(), "SERVING")

    def test_ingest_counts(self) -> None:
        self.assertEqual(self.ingested.batches, 3)  # 800 samples in batches of 300
        self.assertEqual(self.ingested.samples, 2 * SAMPLES)
        self.assertEqual(self.ingested.accepted, 2 * SAMPLES)
        self.assertEqual(self.ingested.rejected, 0)
        self.assertEqual(len(self.ingested.errors), 0)

    def test_ingest_rejects_replaces_and_keeps_first(self) -> None:
        answer = self.historian.ingest([
            ("scratch", 0, 1.0),
            {"tag": "scratch", "timestamp_us": 0, "value": 2.0},     # replaces
            ("scratch", 1_000_000, math.nan),                       # GOOD must be finite
            ("scratch", 2_000_000, math.nan, "BAD"),                # BAD may be NaN
            common_pb2.Sample(tag="scratch", timestamp_us=-1, value=0.0),
        ])
        self.assertEqual((answer.samples, answer.accepted, answer.replaced, answer.rejected),
                         (5, 2, 1, 2))
        self.assertEqual([(e.sample_index, e.field) for e in answer.errors],
                         [(2, "value"), (4, "timestamp_us")])
        kept = self.historian.ingest([("scratch", 0, 3.0)], keep_first=True)
        self.assertEqual(kept.kept_first_skipped, 1)
        stored = self.historian.query("scratch").series[0].points
        self.assertEqual([(p.timestamp_us, p.quality) for p in stored],
                         [(0, common_pb2.QUALITY_GOOD), (2_000_000, common_pb2.QUALITY_BAD)])
        self.assertEqual(stored[0].value, 2.0)
        self.assertTrue(math.isnan(stored[1].value))
        good = self.historian.query("scratch", exclude_bad=True).series[0].points
        self.assertEqual(len(good), 1)

    def test_ingest_raises_the_callers_exception(self) -> None:
        def samples():
            yield ("scratch2", 0, 1.0)
            raise KeyError("broken source")

        with self.assertRaises(KeyError):
            self.historian.ingest(samples(), batch_size=1)

    def test_create_model_fills_server_defaults(self) -> None:
        spec = self.created.spec
        self.assertEqual(spec.name, "plant")
        self.assertEqual(spec.nmpc.prediction_horizon, 10)
        self.assertEqual(spec.predictor, models_pb2.PREDICTOR_VARIANT_AUTO)
        self.assertEqual(self.created.active_rule_set_version, 0)
        self.assertIn("plant", [m.spec.name for m in self.operator.list_models()])

    def test_rebuild_reports_progress_and_activates(self) -> None:
        phases = [p.phase for p in self.progress]
        self.assertEqual(sorted(set(phases), key=PHASES.index), PHASES)
        self.assertEqual(phases, sorted(phases, key=PHASES.index), "phases out of order")
        for phase in PHASES:
            fractions = [p.fraction for p in self.progress if p.phase == phase]
            self.assertEqual(fractions, sorted(fractions), f"phase {phase}")
            self.assertTrue(all(0.0 <= f <= 1.0 for f in fractions))
        self.assertEqual(self.built.rule_set_version, 1)
        self.assertTrue(self.built.activated)
        self.assertEqual(self.built.samples_used, 2 * SAMPLES)
        self.assertGreater(self.built.fractal_rule_count, 0)
        self.assertTrue(self.built.validation.validated, self.built.validation.note)
        self.assertEqual(self.operator.get_model("plant").active_rule_set_version, 1)
        rule_sets = self.operator.list_rule_sets("plant")
        self.assertEqual(rule_sets.active_version, 1)
        self.assertEqual([r.version for r in rule_sets.rule_sets], [1])

    def test_rebuild_callback_exception_propagates(self) -> None:
        self.admin.create_model(plant_spec("cancelled"))

        def stop(progress: models_pb2.RebuildProgress) -> None:
            raise RuntimeError(f"stop at phase {progress.phase}")

        with self.assertRaisesRegex(RuntimeError, "stop at phase"):
            self.admin.rebuild("cancelled", stop, skip_activation=True)

    def test_predict_from_historian_follows_the_plant(self) -> None:
        answer = self.operator.predict("plant", 8, {"u": 0.5})
        predicted = fmpc.values_by_tag(answer.predicted_outputs)
        self.assertEqual(list(predicted), ["y"])
        self.assertEqual(len(predicted["y"]), 8)
        self.assertEqual(len(answer.coverage), 8)
        self.assertTrue(all(math.isfinite(v) for v in predicted["y"]))
        truth = plant_response(self.last("y"), [0.5], 8)
        for step, (got, want) in enumerate(zip(predicted["y"], truth)):
            self.assertAlmostEqual(got, want, delta=0.1, msg=f"step {step + 1}")
        self.assertEqual(answer.rule_set_version, 1)
        self.assertEqual(answer.window_end_timestamp_us, (SAMPLES - 1) * 1_000_000)
        self.assertEqual(answer.out_of_range_steps, 0)

    def test_predict_with_window_and_plan(self) -> None:
        answer = self.operator.predict("plant", 6, {"u": [0.5, 0.75]},
                                       window={"y": [2.0, 2.0], "u": [0.25]})
        predicted = fmpc.values_by_tag(answer.predicted_outputs)["y"]
        truth = plant_response(2.0, [0.5, 0.75], 6)
        self.assertEqual(len(predicted), 6)
        for step, (got, want) in enumerate(zip(predicted, truth)):
            self.assertAlmostEqual(got, want, delta=0.1, msg=f"step {step + 1}")
        self.assertEqual(answer.window_end_timestamp_us, 0)

    def test_move_toward_set_point(self) -> None:
        answer = self.operator.move("plant", {"y": 5.0})
        move = fmpc.values_by_tag(answer.move)
        self.assertEqual(list(move), ["u"])
        self.assertGreaterEqual(move["u"], 0.0)
        self.assertLessEqual(move["u"], 1.0)
        # Default rate limit: 10 % of the input's span per sample period, from u_{k-1}.
        self.assertLessEqual(abs(move["u"] - self.last("u")), 0.1 + 1e-9)
        self.assertNotEqual(answer.summary.status, control_pb2.SOLVER_STATUS_UNSPECIFIED)
        self.assertNotEqual(answer.summary.rung, control_pb2.FALLBACK_RUNG_UNSPECIFIED)
        self.assertIn(answer.summary.status, (control_pb2.SOLVER_STATUS_CONVERGED,
                                              control_pb2.SOLVER_STATUS_ACCEPTABLE,
                                              control_pb2.SOLVER_STATUS_ITERATION_LIMIT,
                                              control_pb2.SOLVER_STATUS_TIME_LIMIT,
                                              control_pb2.SOLVER_STATUS_STALLED),
                      answer.summary.message)
        self.assertEqual(len(fmpc.values_by_tag(answer.plan)["u"]), 10)
        predicted = fmpc.values_by_tag(answer.predicted_outputs)["y"]
        self.assertEqual(len(predicted), 10)
        self.assertLess(abs(predicted[-1] - 5.0), abs(self.last("y") - 5.0))
        disturbance = fmpc.values_by_tag(answer.estimated_disturbance)
        self.assertEqual(list(disturbance), ["y"])
        self.assertTrue(math.isfinite(disturbance["y"]))
        self.assertEqual(answer.window_end_timestamp_us, (SAMPLES - 1) * 1_000_000)

    def test_move_with_overrides(self) -> None:
        answer = self.operator.move(
            "plant", {"y": 5.0},
            overrides={"prediction_horizon": 5, "input_limits": [{"tag": "u", "u_max": 0.65}]})
        self.assertLessEqual(answer.move[0].value, 0.65 + 1e-9)
        self.assertEqual(len(answer.plan[0].values), 5)
        self.assertTrue(all(v <= 0.65 + 1e-9 for v in answer.plan[0].values))

    def test_query_newest_and_range(self) -> None:
        answer = self.historian.query(["y", "u"], limit=3, newest_first=True)
        self.assertEqual([s.tag for s in answer.series], ["y", "u"])
        newest = [(k * 1_000_000) for k in (SAMPLES - 1, SAMPLES - 2, SAMPLES - 3)]
        expected = {tag: [v for t, ts, v in self.data if t == tag and ts in newest][::-1]
                    for tag in ("y", "u")}
        for series in answer.series:
            self.assertEqual([p.timestamp_us for p in series.points], newest)
            self.assertEqual([p.value for p in series.points], expected[series.tag])
            self.assertTrue(series.truncated)
        ranged = self.historian.query("y", from_us=10_000_000, to_us=13_000_000).series[0]
        self.assertEqual([p.timestamp_us for p in ranged.points],
                         [10_000_000, 11_000_000, 12_000_000])
        self.assertFalse(ranged.truncated)
        self.assertTrue({"u", "y"} <= {t.name for t in self.historian.list_tags()})

    def test_bad_requests_name_the_field(self) -> None:
        invalid, not_found = grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.NOT_FOUND
        error = self.assert_fmpc_error(lambda: self.operator.predict("plant", 0, {"u": 0.5}),
                                       invalid, "horizon")
        self.assertEqual(error.method, "Control.Predict")
        self.assert_fmpc_error(lambda: self.operator.predict("nope", 5, {"u": 0.5}),
                               not_found, "model")
        self.assert_fmpc_error(lambda: self.operator.predict("plant", 5, {"u": math.inf}),
                               invalid, "planned_inputs[0].values[0]")
        self.assert_fmpc_error(lambda: self.operator.move("plant", {"y": math.nan}),
                               invalid, "set_points[0].value")
        self.assert_fmpc_error(lambda: self.historian.query(["y", "nope"]),
                               not_found, "tags[1]")
        bad = plant_spec("bad")
        bad["outputs"][0]["range_hi"] = 0.0
        self.assert_fmpc_error(lambda: self.admin.create_model(bad), invalid,
                               "spec.outputs[0].range_hi")
        with self.assertRaises(fmpc.FmpcError) as caught:
            self.admin.create_model(plant_spec("plant"))
        self.assertEqual(caught.exception.code, grpc.StatusCode.ALREADY_EXISTS)
        with self.assertRaisesRegex(ValueError, "spec"):
            self.admin.create_model({"name": "x", "no_such_field": 1})

    def test_tokens_and_roles(self) -> None:
        with self.assertRaises(fmpc.FmpcError) as caught:
            self.historian.create_model(plant_spec("denied"))
        self.assertEqual(caught.exception.code, grpc.StatusCode.PERMISSION_DENIED)
        with fmpc.Client(self.server.address) as anonymous:
            with self.assertRaises(fmpc.FmpcError) as caught:
                anonymous.query("y")
        self.assertEqual(caught.exception.code, grpc.StatusCode.UNAUTHENTICATED)
        self.assertIn("authorization", caught.exception.message)

    def test_environment_configures_the_client(self) -> None:
        env = {"FMPC_SERVER": self.server.address, "FMPC_TOKEN": HISTORIAN_TOKEN}
        with mock.patch.dict(os.environ, env), fmpc.Client() as client:
            self.assertEqual(client.server, self.server.address)
            self.assertEqual(len(client.query("y", limit=1).series[0].points), 1)
        with self.assertRaisesRegex(ValueError, "plaintext"):
            fmpc.Client("192.0.2.1:50051", token=ADMIN_TOKEN)
        with self.assertRaisesRegex(ValueError, "ca_cert"):
            fmpc.Client(self.server.address, ca_cert=str(Path(self.tmp.name) / "missing.pem"))

    def test_unreachable_server_is_unavailable(self) -> None:
        with fmpc.Client("127.0.0.1:1", timeout=5) as client:
            with self.assertRaises(fmpc.FmpcError) as caught:
                client.health()
        self.assertIn(caught.exception.code, (grpc.StatusCode.UNAVAILABLE,
                                              grpc.StatusCode.DEADLINE_EXCEEDED))


class Lifecycle(unittest.TestCase):
    """SIGTERM ends the server with exit code 0 and what Ingest acknowledged is still there
    after a restart on the same file (authentication off: no tokens)."""

    def test_sigterm_exits_zero_and_samples_persist(self) -> None:
        with tempfile.TemporaryDirectory(prefix="fmpc-python-") as tmp:
            server = ServerProcess(Path(tmp))
            try:
                with fmpc.Client(server.start()) as client:
                    self.assertEqual(client.ingest(plant_data(20)).accepted, 40)
                self.assertEqual(server.stop(), 0, server.log())
                with fmpc.Client(server.start()) as client:
                    self.assertEqual(client.health(), "SERVING")
                    series = client.query(["y", "u"]).series
                    self.assertEqual([len(s.points) for s in series], [20, 20])
                self.assertEqual(server.stop(), 0, server.log())
            finally:
                server.kill()


def _pip_missing() -> Optional[str]:
    missing = [m for m in ("pip", "setuptools", "wheel") if importlib.util.find_spec(m) is None]
    if missing:
        return (f"{sys.executable} lacks {', '.join(missing)}: apt-get install python3-pip "
                f"python3-setuptools python3-wheel (deploy/install-deps.sh)")
    return None


@unittest.skipIf(_pip_missing(), _pip_missing() or "")
class PipInstall(unittest.TestCase):
    """`pip install` of client/python works offline (no index, no build isolation): the stubs
    are generated during the build and the installed package talks to a real server."""

    @classmethod
    def setUpClass(cls) -> None:
        cls.tmp = tempfile.TemporaryDirectory(prefix="fmpc-python-pip-")
        cls.server = ServerProcess(Path(cls.tmp.name))
        cls.address = cls.server.start()

    @classmethod
    def tearDownClass(cls) -> None:
        code = cls.server.stop()
        cls.tmp.cleanup()
        if code != 0:
            raise AssertionError(f"fmpc-server exited {code} on SIGTERM")

    def checkout_copy(self, name: str) -> Path:
        """client/python and proto/ copied as in the checkout, so the build writes nothing
        into the source tree; returns the copy of client/python."""
        root = Path(self.tmp.name) / name
        ignore = shutil.ignore_patterns("build", "dist", "*.egg-info", "__pycache__", "v1")
        shutil.copytree(SOURCE_DIR, root / "client" / "python", ignore=ignore)
        shutil.copytree(PROTO_DIR, root / "proto")
        return root / "client" / "python"

    def run_checked(self, command: list[str], **kwargs) -> str:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_CACHE_DIR="1",
                   PIP_ROOT_USER_ACTION="ignore", PYTHONDONTWRITEBYTECODE="1",
                   **kwargs.pop("env", {}))
        result = subprocess.run(command, env=env, capture_output=True, text=True,
                                cwd=self.tmp.name, timeout=240, check=False, **kwargs)
        self.assertEqual(result.returncode, 0,
                         f"{' '.join(command)}\n{result.stdout}\n{result.stderr}")
        return result.stdout

    def health_through(self, python: str, env: Optional[dict] = None) -> str:
        script = ("import fmpc, fmpc.v1.control_pb2_grpc, sys; "
                  f"print(fmpc.__file__); print(fmpc.Client('{self.address}').health())")
        return self.run_checked([python, "-c", script], env=env or {})

    def test_target_install(self) -> None:
        source = self.checkout_copy("target")
        target = Path(self.tmp.name) / "site"
        # --no-deps: with --target pip ignores the installed packages, so it would look for
        # grpcio and protobuf in the (absent) index; Debian's are on sys.path anyway.
        self.run_checked([sys.executable, "-m", "pip", "install", "--no-index",
                          "--no-build-isolation", "--no-deps", "--target", str(target),
                          str(source)])
        for stub in ("common_pb2.py", "historian_pb2_grpc.py", "models_pb2.py",
                     "control_pb2_grpc.py", "control_pb2.pyi"):
            self.assertTrue((target / "fmpc" / "v1" / stub).is_file(), stub)
        printed = self.health_through(sys.executable, {"PYTHONPATH": str(target)}).split()
        self.assertEqual(printed, [str(target / "fmpc" / "__init__.py"), "SERVING"])

    def test_venv_install_uses_debian_grpc(self) -> None:
        source = self.checkout_copy("venv")
        venv = Path(self.tmp.name) / "venv"
        self.run_checked([sys.executable, "-m", "venv", "--system-site-packages",
                          "--without-pip", str(venv)])
        python = str(venv / "bin" / "python")
        # Dependencies resolved against the system's grpcio and protobuf, no index.
        self.run_checked([python, "-m", "pip", "install", "--no-index", "--no-build-isolation",
                          str(source)])
        printed = self.health_through(python).split()
        self.assertTrue(printed[0].startswith(str(venv)), printed[0])
        self.assertEqual(printed[1], "SERVING")


if __name__ == "__main__":
    unittest.main(verbosity=2)
