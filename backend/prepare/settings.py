"""The one table of settings.

Every setting has a name, a type, a default and help text, and is read from
the ``PREPARE_<NAME>`` environment variable. :func:`Settings.from_env`
validates all of them at start-up, so a typo fails loudly before any work.

A frozen dataclass, not pydantic-settings: the CLI's parser and ``prepare --help`` import
this module, and it loads nothing beyond the standard library (tests/test_layers.py checks
that ``import prepare.cli`` loads no third-party package); the checks that cross settings (a
gap no shorter than the clock, the recall target and its audits) read better as the rules
below, each naming its variable.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, get_args

from prepare.errors import ConfigError

# the training presets' names, declared here (no heavy import at start-up) and checked
# against prepare.train.PRESETS by tests/test_settings.py
PresetName = Literal["fast", "paper"]  # a preset by name (prepare.train.Preset: its fields)
PRESET_NAMES: tuple[str, ...] = get_args(PresetName)
SweepKind = Literal["history", "lookahead"]  # what a sweep varies
SWEEP_KINDS: tuple[str, ...] = get_args(SweepKind)
# the detectors' names, for the same reason (tests/test_settings.py: prepare.detect.DETECTORS)
DETECTOR_NAMES = ("combined", "kinematic", "paper", "stance")
# the robots the tool knows, each described in prepare.robot.robots (which imports these)
RobotName = Literal["boston_dynamics_spot", "unitree_go1"]
ROBOT_NAMES: tuple[str, ...] = get_args(RobotName)
REPO_ROOT = Path(__file__).resolve().parents[2]
HISTORY_MS = 3600  # the paper's 3.6 s of history: every training request's default
SLIP_CUE_MPS = 0.055  # see slip_cue_mps: `bench/detect.py --choose` measured 0.0557 m/s


def _setting(default: Any, help: str) -> Any:
    return dataclasses.field(default=default, metadata={"help": help})


@dataclasses.dataclass(frozen=True)
class Setting:
    name: str
    type: type
    default: Any
    help: str

    @property
    def env(self) -> str:
        return f"PREPARE_{self.name.upper()}"


def _parse(setting: Setting, raw: str) -> Any:
    try:
        if setting.type is bool:
            lowered = raw.strip().lower()
            if lowered in {"1", "true", "yes", "on"}:
                return True
            if lowered in {"0", "false", "no", "off"}:
                return False
            raise ValueError(raw)
        if setting.type is Path:
            return Path(raw)
        return setting.type(raw)
    except ValueError:
        raise ConfigError(
            f"{setting.env}={raw!r} is not a valid {setting.type.__name__}", key=setting.env
        ) from None


@dataclasses.dataclass(frozen=True)
class Settings:
    """Validated settings. Build with :meth:`from_env` or ``Settings(**overrides)``."""

    data_dir: Path = _setting(
        Path("./data"), "Folder for annotations.db, run arrays, uploads and models."
    )
    schema_dir: Path = _setting(
        REPO_ROOT / "schema", "Folder of the numbered SQL migrations applied on start-up."
    )
    host: str = _setting("127.0.0.1", "Address the web app binds to.")
    port: int = _setting(8000, "Port the web app listens on.")
    model_clock_ms: int = _setting(
        60, "Period of the uniform tick clock, in ms (the paper: 60 samples per 3.6 s)."
    )
    max_gap_ms: int = _setting(
        500,
        "A stamp gap longer than this splits the tick clock: nothing is interpolated across it.",
    )
    max_upload_bytes: int = _setting(
        2 * 1024**3, "Largest log file accepted for ingest, in bytes (default 2 GiB)."
    )
    max_json_bytes: int = _setting(
        1024**2,
        "Largest request body of any route but the upload and the label import (which stream "
        "to their own limits), in bytes; a larger one gets a 413 before it is parsed.",
    )
    max_inflate_ratio: float = _setting(
        50.0,
        "Most a log's compressed parts may decompress to, as a multiple of the file's "
        "size (joint states compress about 10x; more is refused as a decompression bomb).",
    )
    max_bad_fraction: float = _setting(
        0.5, "Largest share of samples with NaN/inf that ingest drops before refusing the file."
    )
    demo: bool = _setting(
        True, "On first start with an empty database, load the built-in demo log."
    )
    worker: bool = _setting(
        True, "`prepare serve` also starts a worker process for jobs (off when one runs apart)."
    )
    robot: str = _setting(
        "",
        "The robot of a log that does not say: one of "
        + ", ".join(ROBOT_NAMES)
        + ". Empty: its joint names choose it (Spot's or Unitree's), or --robot / the upload's "
        "robot field does.",
    )
    job_poll_ms: int = _setting(200, "How often an idle worker looks for queued jobs, in ms.")
    job_time_scale: float = _setting(
        1.0,
        "Multiplies every job's wall-time limit (each kind's, scaled by its input; the "
        "supervisor stops a worker whose job runs past it): above 1 on a slow machine.",
    )
    detector: str = _setting(
        "stance",
        "Detector run on each new run: stance (the ground speed "
        "of stance feet), combined, kinematic or paper (the PrePARE "
        "isolation forest).",
    )
    contamination: float = _setting(
        0.05,
        "Operating point of the detectors without a unit (paper, kinematic, combined): the "
        "share of ticks flagged anomalous.",
    )
    slip_cue_mps: float = _setting(
        SLIP_CUE_MPS,
        "Operating point of the stance detector until a site's audits choose one: the "
        "contact-point ground speed of a stance foot above the run's noise floor [m/s] at "
        "which a cue peak becomes a review item (chosen on development logs to hold 95% of "
        "their slip events).",
    )
    min_effort_reduction: float = _setting(
        0.6,
        "The review budget: the least share of a run's ticks left out of review items. Past "
        "it, candidates wait by their peak as a second tier that a lead releases from the run "
        "page (0: no budget).",
    )
    max_item_s: float = _setting(
        3.0, "Longest review item, in s: a longer merged region is split at its quietest ticks."
    )
    target_recall: float = _setting(
        0.98,
        "Recall of slips that detection aims at: once enough audited slips are confirmed, "
        "the site's threshold is the highest whose 95% lower bound reaches it.",
    )
    min_audited_slips: int = _setting(
        30,
        "Slips confirmed in blind audits before the threshold is chosen by recall (until "
        "then the detector's default applies: PREPARE_SLIP_CUE_MPS for stance, "
        "PREPARE_CONTAMINATION for the others).",
    )
    recall_min_audits: int = _setting(
        20,
        "Reviewed blind-audit windows before the dashboard gives the audited recall as a "
        "figure (before: 'not enough audits yet: N of the M drawn reviewed'); the interval is "
        "honest either way, but a few windows leave it too wide to read.",
    )
    audit_share: float = _setting(
        0.1,
        "Share of the 1 s windows the detector called normal that enter the queue blind "
        "(at 3%, the 30 audited slips the recall rule needs took 7.5 h of logs in "
        "bench/detect.py; at 10%, 2.2 h).",
    )
    double_share: float = _setting(
        0.1, "Share of review items that go to two annotators blind (for agreement)."
    )
    lease_minutes: float = _setting(10.0, "How long an annotator holds a claimed item.")
    max_range_s: float = _setting(
        120.0, "Longest range a lead's free-range label (or an imported label) may cover, in s."
    )
    max_spans: int = _setting(
        0,
        "Most slip spans one label may hold; 0: as many as fit, disjoint and of at least "
        "30 ms, in the longest range and its 1 s of slack each side (4,067 at 120 s).",
    )
    backup_every_h: float = _setting(
        24.0,
        "Hours between the worker's online backups of annotations.db into "
        "$PREPARE_DATA_DIR/backups/ (labels are hours of expert work; 0: off, as the tests "
        "set it).",
    )
    backup_keep: int = _setting(7, "How many scheduled backups are kept (the newest).")
    replay_idle_s: float = _setting(
        900.0,
        "Seconds without a user action (camera, cursor, playback, a label) after which a replay "
        "session ends even with its page open; the page says 'paused: click to resume'.",
    )
    demo_login: bool = _setting(
        True,
        "Log a browser on this machine in as the demo lead (a lead: it can upload, label, "
        "train and download models) when it opens the app by a loopback name, directly, not "
        "through a proxy. Demo sessions end with the process.",
    )
    trusted_proxies: str = _setting(
        "",
        "Comma-separated addresses of reverse proxies whose X-Forwarded-For/-Proto the "
        "server believes (the client's address, and https for Secure cookies); none by "
        "default.",
    )
    allowed_hosts: str = _setting(
        "",
        "Comma-separated Host names (name or name:port) the app answers to; others get "
        "400. Default on a loopback bind: localhost, 127.0.0.1 and [::1] with the port; "
        "required on any other bind; '*' answers any Host.",
    )
    retrain_after_labels: int = _setting(
        20, "Start a retraining job once this many labels arrived since the last one (0: never)."
    )
    train_preset: str = _setting("fast", "Preset of automatic retraining: fast or paper.")
    min_active_f: float = _setting(
        0.2,
        "Grouped out-of-fold event F a new model needs to become active by itself, a floor "
        "beside its verdict, which must be usable (and no lower than the active model's on "
        "the same labels); a lead can promote any, with a reason when it is not usable.",
    )
    train_jobs: int = _setting(2, "Local processes for the fits of a training job.")
    dask_address: str = _setting(
        "", "Dask scheduler (e.g. tcp://10.0.0.5:8786): training's fits then run on that cluster."
    )
    dask_fallback: bool = _setting(
        False,
        "Train locally when the Dask scheduler cannot be reached, instead of failing the "
        "job (docker-compose.yml's worker: the scheduler runs only under --profile dask).",
    )

    def __post_init__(self) -> None:
        for name in ("data_dir", "schema_dir"):
            object.__setattr__(self, name, Path(getattr(self, name)))
        self._check_ingest_and_detect()
        self._check_review_and_jobs()

    def _check_ingest_and_detect(self) -> None:
        clock = self.model_clock_ms
        self._require(clock > 0, "model_clock_ms", "must be > 0")
        self._require(
            self.max_gap_ms >= clock, "max_gap_ms", f"must be >= PREPARE_MODEL_CLOCK_MS={clock}"
        )
        self._require(self.max_inflate_ratio >= 1, "max_inflate_ratio", "must be >= 1")
        self._require(self.max_upload_bytes > 0, "max_upload_bytes", "must be > 0")
        self._require(0.0 <= self.max_bad_fraction <= 1.0, "max_bad_fraction", "must be in [0, 1]")
        for key in ("contamination", "audit_share", "double_share"):
            self._require(0.0 <= getattr(self, key) <= 0.5, key, "must be in [0, 0.5]")
        cue = self.slip_cue_mps
        self._require(0.0 < cue < 10.0, "slip_cue_mps", "must be a speed in (0, 10) m/s")
        self._require(self.max_item_s >= 1.0, "max_item_s", "must be >= 1 (one window)")
        self._require(
            0.0 <= self.min_effort_reduction < 1.0, "min_effort_reduction", "must be in [0, 1)"
        )
        names = ", ".join(DETECTOR_NAMES)
        self._require(self.detector in DETECTOR_NAMES, "detector", f"is not one of {names}")
        robots = ", ".join(ROBOT_NAMES)
        self._require(self.robot in ("", *ROBOT_NAMES), "robot", f"is not empty or one of {robots}")

    def _check_review_and_jobs(self) -> None:
        self._require(0.0 <= self.min_active_f <= 1.0, "min_active_f", "must be in [0, 1]")
        self._require(
            0.5 <= self.target_recall < 1.0 and self.min_audited_slips >= 1,
            "target_recall",
            f"must be in [0.5, 1) and PREPARE_MIN_AUDITED_SLIPS={self.min_audited_slips} >= 1",
        )
        self._require(self.recall_min_audits >= 1, "recall_min_audits", "must be >= 1")
        self._require(self.replay_idle_s > 0, "replay_idle_s", "must be > 0 seconds")
        self._require(
            self.backup_every_h >= 0 and self.backup_keep >= 1,
            "backup_every_h",
            f"must be >= 0 (0: off) and PREPARE_BACKUP_KEEP={self.backup_keep} >= 1",
        )
        self._require(self.lease_minutes > 0, "lease_minutes", "must be > 0")
        self._require(self.job_time_scale > 0, "job_time_scale", "must be > 0")
        self._require(self.max_range_s >= 1.0, "max_range_s", "must be >= 1 s")
        self._require(self.max_spans >= 0, "max_spans", "must be >= 0 (0: as many as fit)")
        self._require(self.max_json_bytes >= 1024, "max_json_bytes", "must be >= 1024")
        retrain = self.retrain_after_labels
        self._require(
            self.train_jobs >= 1 and retrain >= 0,
            "train_jobs",
            f"must be >= 1 and PREPARE_RETRAIN_AFTER_LABELS={retrain} >= 0",
        )
        presets = ", ".join(PRESET_NAMES)
        self._require(self.train_preset in PRESET_NAMES, "train_preset", f"is not one of {presets}")
        self._require(0 < self.port < 65536, "port", "is not a TCP port")

    def _require(self, ok: bool, field: str, rule: str) -> None:
        """A :class:`ConfigError` naming ``field``'s variable and its value (a text quoted)
        before ``rule``, unless ``ok``."""
        if not ok:
            value = getattr(self, field)
            shown = repr(value) if isinstance(value, str) else value
            key = f"PREPARE_{field.upper()}"
            raise ConfigError(f"{key}={shown} {rule}", key=key)

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: Any) -> Settings:
        environ = os.environ if environ is None else environ
        unknown = sorted(
            k
            for k in environ
            if k.startswith("PREPARE_") and k[len("PREPARE_") :].lower() not in _BY_NAME
        )
        if unknown:
            raise ConfigError(
                f"unknown setting {unknown[0]}; known: " + ", ".join(s.env for s in SETTINGS),
                key=unknown[0],
            )
        values = {s.name: _parse(s, environ[s.env]) for s in SETTINGS if s.env in environ}
        values.update(overrides)
        return cls(**values)

    @property
    def db_path(self) -> Path:
        return self.data_dir / "annotations.db"

    @property
    def tick_ns(self) -> int:
        """One tick of the uniform clock (``PREPARE_MODEL_CLOCK_MS``) in nanoseconds."""
        return self.model_clock_ms * 1_000_000

    model_clock_ns = tick_ns  # the name it had before "tick" (the glossary's alias)


def settings_help() -> str:
    """A Markdown table of every setting, for the README (checked by a test)."""
    rows = ["| variable | default | meaning |", "| --- | --- | --- |"]
    for s in SETTINGS:
        default = s.default
        if isinstance(default, Path) and default.is_absolute():
            default = "<repo>/" + str(default.relative_to(REPO_ROOT))
        rows.append(f"| `{s.env}` | `{default}` | {s.help} |")
    return "\n".join(rows)


# Annotations are strings under `from __future__ import annotations`.
_TYPES: dict[Any, type] = {"Path": Path, "str": str, "int": int, "float": float, "bool": bool}
SETTINGS: tuple[Setting, ...] = tuple(
    Setting(f.name, _TYPES[f.type], f.default, f.metadata["help"])
    for f in dataclasses.fields(Settings)
)
_BY_NAME = {s.name: s for s in SETTINGS}
