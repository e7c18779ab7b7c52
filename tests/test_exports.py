"""The public surface is pinned: a change to it is a deliberate change to this test."""

import inspect

import prepare
import prepare.detect
import prepare.ingest
import prepare.replay
import prepare.review
import prepare.robot
import prepare.simulate
import prepare.stats


def test_public_names():
    assert prepare.__all__ == ["PrepareError", "Settings", "__version__"]
    assert prepare.robot.__all__ == [
        "JOINTS",
        "KINDS",
        "LEGS",
        "SIGNALS",
        "canonical_joint",
        "efforts",
        "knee_efforts",
        "load_joint_map",
        "parse_joint_map",
        "positions",
        "signal_index",
        "velocities",
    ]
    assert sorted(prepare.ingest.__all__) == sorted(
        [
            "FORMATS",
            "IngestResult",
            "LogData",
            "Run",
            "RunArrays",
            "StoredArrays",
            "get_run",
            "ingest_file",
            "list_runs",
            "load_arrays",
            "model_clock",
            "read_log",
            "sha256_file",
            "sniff_format",
            "sweep_orphans",
        ]
    )
    assert sorted(prepare.detect.__all__) == sorted(
        [
            "PEAKED",
            "SPEED",
            "candidates",
            "detector_items",
            "operating_point",
            "overlapping",
            "peaks",
            "DEFAULT_DETECTOR",
            "DETECTORS",
            "MAX_CONTAMINATION",
            "Detection",
            "FootCues",
            "RangeCues",
            "SLIP_SPEED_MPS",
            "RunSignals",
            "ScoreTrace",
            "WINDOW_NS",
            "check_operating_point",
            "coverage",
            "covered",
            "describe_operating_point",
            "detect_run",
            "effort_reduction",
            "events",
            "flag",
            "foot_cues",
            "foot_slip_speed",
            "range_cues",
            "get_detection",
            "inside",
            "load_scores",
            "merge_items",
            "score_arrays",
            "score_trace",
            "tradeoff",
            "windows",
        ]
    )
    assert sorted(prepare.review.__all__) == sorted(
        [
            "RecallEstimate",
            "Stratum",
            "StratumCounts",
            "deciding_label",
            "run_strata",
            "sampled_strata",
            "stratified_recall",
            "EXPORT_FORMATS",
            "Format",
            "ORDERS",
            "Order",
            "VERDICTS",
            "BadLabel",
            "ClaimedItem",
            "ImportResult",
            "ItemState",
            "LabelEvent",
            "LabelIn",
            "Span",
            "SpanIn",
            "add_audits_and_doubles",
            "adjudication_queue",
            "confirmed_slips",
            "current_labels",
            "export",
            "get_event",
            "get_item",
            "import_csv",
            "item_states",
            "items_left",
            "next_item",
            "normal_windows",
            "release",
            "submit",
            "undo",
            "OperatingPoint",
            "ScoredSlip",
            "choose",
            "current_operating_point",
            "recall_at",
            "scored_slips",
            "spans_of",
            "store_operating_point",
            "wilson",
        ]
    )
    assert prepare.stats.__all__ == [
        "RunWork",
        "Stats",
        "cohen_kappa",
        "compute_stats",
        "wilson",
        "worklist",
    ]
    assert prepare.replay.__all__ == [
        "CONTEXT_NS",
        "RELAY_HEADER",
        "Framing",
        "ItemRange",
        "ReplayData",
        "ReplayManager",
        "ReplaySession",
        "ReplayState",
        "SpotScene",
    ]
    assert sorted(prepare.simulate.__all__) == sorted(
        [
            "CONTROLLERS",
            "LOAD_N",
            "SLIP_MIN_S",
            "SLIP_SPEED_MPS",
            "STANCE_MIN_S",
            "SURFACES",
            "TERRAINS",
            "SimResult",
            "load_truth",
            "simulate",
            "ODOMETRY_MODES",
            "SENSOR_MODELS",
            "Sensors",
            "WalkParams",
        ]
    )
    from prepare import jobs, models, predict, train

    assert predict.__all__ == [
        "Deployment",
        "DeploymentRef",
        "MAX_GAP_NS",
        "ModeChange",
        "Prediction",
        "PredictorError",
        "RiskGrid",
        "SafeMode",
        "SlipPredictor",
        "deployment",
        "latest_deployment",
        "list_deployments",
        "merge_grids",
        "predict_logs",
        "risk_png",
        "risk_svg",
        "store_deployment",
    ]
    assert sorted(train.__all__) == sorted(
        [
            "MODELS",
            "PRESETS",
            "SPLITS",
            "THRESHOLD",
            "EvalTicks",
            "LabelledData",
            "Preset",
            "TimeDelayEmbedding",
            "TrainResult",
            "boosting_trees",
            "build",
            "deployable",
            "event_metrics",
            "feature_spec",
            "folds",
            "get_preset",
            "label_snapshot",
            "make_pipeline",
            "metrics",
            "model_sequence",
            "run_channels",
            "tick_labels",
            "train_model",
        ]
    )
    assert sorted(models.__all__) == sorted(
        [
            "FILES",
            "Experiment",
            "ModelSummary",
            "ModelVersion",
            "PSlipTrace",
            "active_model",
            "candidate_why",
            "code_version",
            "deployment_svg",
            "export",
            "get_experiment",
            "get_model",
            "list_experiments",
            "list_models",
            "load_model",
            "model_dir",
            "p_slip_trace",
            "promote",
            "rank_items",
            "register",
            "rollback",
            "sha256",
            "store_experiment",
            "sweep_svg",
        ]
    )
    for module in (
        prepare,
        prepare.ingest,
        prepare.robot,
        prepare.detect,
        prepare.review,
        prepare.stats,
        prepare.simulate,
        train,
        models,
        predict,
        jobs,
    ):
        for name in module.__all__:
            obj = getattr(module, name)  # AttributeError: __all__ names what is not there
            if inspect.isclass(obj) or inspect.isfunction(obj):
                # a public class or function without its own docstring fails (not inherited)
                assert (obj.__doc__ or "").strip(), f"{module.__name__}.{name} has no docstring"


def test_doctests_run():
    import doctest

    import prepare.detect as detect
    import prepare.ingest as ingest
    import prepare.robot.joints as joints

    for module in (joints, ingest, detect):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0


def test_csv_cells_that_a_spreadsheet_would_run_are_quoted_and_come_back(db, tmp_path, make_mcap):
    """An annotator's comment =HYPERLINK(...) and names starting with = + - @ are exported
    with a leading quote (OWASP's rule) and imported back without it: the round trip gives
    the same labels. Numbers stay numbers; a 100 KB annotator name is refused at import."""
    import csv
    import io

    import pytest

    from prepare.csvcells import restore, safe
    from prepare.errors import BadLabel
    from prepare.ingest import ingest_file
    from prepare.review import LabelIn, current_labels, export, import_csv, submit
    from prepare.settings import Settings

    assert [safe(x) for x in ("=1+1", "+1", "-x", "@a", "\tx", "ok", -5)] == [
        "'=1+1",
        "'+1",
        "'-x",
        "'@a",
        "'\tx",
        "ok",
        -5,
    ]
    assert restore("'=1+1") == "=1+1" and restore("'quoted") == "'quoted"
    s = Settings(data_dir=tmp_path / "data")
    run = ingest_file(db, s, make_mcap()).run
    a = run.start_ns
    evil = '=HYPERLINK("http://evil.example/steal?"&A2,"Open log")'
    rows = "".join(
        f"{run.id},{a + k * 10**9},{a + (k + 1) * 10**9},no_slip,{name}\n"
        for k, name in enumerate(["=cmd", "+sum", "-minus", "@at"])
    )
    assert import_csv(db, "run_id,start_ns,end_ns,verdict,annotator\n" + rows)["imported"] == 4
    submit(
        db,
        LabelIn(
            "unsure", run_id=run.id, start_ns=a + 5 * 10**9, end_ns=a + 6 * 10**9, comment=evil
        ),
        annotator="ann",
    )
    export(db, "csv", tmp_path / "l.csv")
    text = (tmp_path / "l.csv").read_text()
    cells = [c for r in csv.reader(io.StringIO(text)) for c in r]
    assert not any(c.startswith(("=", "+", "@")) for c in cells)
    assert "'=cmd" in cells and "'" + evil in cells
    before = sorted(x["annotator"] for x in current_labels(db) if x["role"] == "import")
    db.execute("DELETE FROM label_events")
    import_csv(db, text)
    assert sorted(x["annotator"] for x in current_labels(db) if x["role"] == "import") == sorted(
        before + ["ann"]
    )
    with pytest.raises(BadLabel, match="an annotator name of 100000 characters"):
        import_csv(
            db,
            "run_id,start_ns,end_ns,verdict,annotator\n"
            f"{run.id},{a},{a + 1},no_slip,{'x' * 100000}\n",
        )


def test_what_one_package_imports_from_another_is_in_its_all():
    """Derived, not copied: a name another package takes from ``prepare.x`` is part of
    ``prepare.x``'s public API, so it must be in its ``__all__`` (a private helper that other
    packages use is an API nobody declared)."""
    import ast
    import importlib
    from pathlib import Path

    root = Path(prepare.__file__).parent
    undeclared = []
    for path in root.rglob("*.py"):
        own = path.relative_to(root).parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.module):
                continue
            parts = node.module.split(".")
            if parts[0] != "prepare" or len(parts) != 2 or parts[1] == own:
                continue
            module = importlib.import_module(node.module)
            public = getattr(module, "__all__", None)
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                is_module = hasattr(module, "__path__") and importlib.util.find_spec(submodule)
                if public is not None and alias.name not in public and not is_module:
                    undeclared.append(f"{path.relative_to(root)}: {submodule}")
    assert undeclared == []
