"""Only a usable version drives the robot (issue 44 item 4): a version trained on a handful
of labels stays a candidate; a lead may activate it by hand, with a reason that is kept."""

from __future__ import annotations

import pytest
from helpers import local_client

from prepare import models as registry
from prepare.errors import Conflict
from prepare.train import train_model

SMALL = {"hgb__max_iter": [60], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]}


@pytest.fixture
def unusable(labelled):
    """A version trained on the first 6 confirmed slips only: not usable, too few events."""
    s, db = labelled
    keep = [
        r[0]
        for r in db.execute(
            "SELECT id FROM label_events WHERE verdict = 'slip' ORDER BY id LIMIT 6"
        )
    ]
    marks = ",".join("?" * len(keep))
    db.execute(f"DELETE FROM label_events WHERE verdict = 'slip' AND id NOT IN ({marks})", keep)
    result = train_model(db, s, preset="fast", grid=SMALL)
    model = registry.register(db, s, result, history_ms=3600, lookahead_ms=0)
    return s, db, model


@pytest.mark.slow
def test_a_version_of_a_handful_of_labels_stays_a_candidate_until_a_lead_says_why(unusable):
    s, db, model = unusable
    assert not model["verdict"]["usable"] and "Not usable yet" in model["verdict"]["text"]
    assert not model["active"] and registry.active_model(db) is None
    assert model["candidate_why"].startswith("it is not usable, so it does not drive a robot")
    with pytest.raises(Conflict, match="is not usable .* say why: --reason"):
        registry.promote(db, model["version"])
    chosen = registry.promote(db, model["version"], reason="field trial on ice, supervised")
    assert chosen["active"] and chosen["activation_reason"] == "field trial on ice, supervised"
    assert chosen["activated_by"] == "lead"


@pytest.mark.slow
def test_the_api_asks_a_reason_for_a_version_that_is_not_usable(unusable, token_for):
    from prepare.api import create_app

    s, db, model = unusable
    with local_client(create_app(s)) as c:
        c.headers["Authorization"] = f"Bearer {token_for('lead')}"
        path = f"/api/models/{model['version']}/promote"
        refused = c.post(path)
        assert refused.status_code == 409 and "say why" in refused.json()["error"]["message"]
        ok = c.post(path, json={"reason": "a supervised trial"})
        assert ok.status_code == 200 and ok.json()["activation_reason"] == "a supervised trial"
        listed = c.get("/api/models").json()["models"][0]
        assert listed["activation_reason"] == "a supervised trial" and listed["active"]
