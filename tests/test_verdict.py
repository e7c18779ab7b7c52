"""The models page's verdict in words: the rules of prepare/models/_verdict.py."""

from prepare.models._verdict import MIN_EVENTS, more_slips, verdict


def _ev(events, caught, alarms, false, per_min=1.0):
    return {
        "events": {
            "events": events,
            "caught": caught,
            "alarms": alarms,
            "false_alarms": false,
            "recall": caught / events if events else 0.0,
            "precision": (alarms - false) / alarms if alarms else 0.0,
            "false_alarms_per_min": per_min,
        }
    }


def test_few_events_missed_slips_and_false_alarms_are_not_usable_yet():
    few = verdict(_ev(8, 1, 3, 1))
    assert not few["usable"]
    assert few["text"].startswith("Not usable yet: it was validated on 8 slip events only")
    assert f"label about {MIN_EVENTS - 8} more slips" in few["text"]
    missed = verdict(_ev(40, 12, 20, 2))
    assert missed["text"].startswith("Not usable yet: it catches 12 of 40 slips in validation")
    assert "label about 40 more slips" in missed["text"]
    noisy = verdict(_ev(40, 30, 100, 70, per_min=6.25))
    assert "70 of its 100 alarms in validation were false (6.2 a minute" in noisy["text"]


def test_a_model_that_catches_most_slips_with_few_false_alarms_is_usable():
    ok = verdict(_ev(50, 40, 45, 10, per_min=1.2))
    assert ok == {
        "usable": True,
        "text": "Usable: it catches 80% of slips in validation (40 of 50), with 1.2 false "
        "alarms a minute of walking.",
    }


def test_the_rule_of_thumb_and_models_without_event_metrics():
    assert [more_slips(n) for n in (0, 5, 20, 35)] == [20, 15, 20, 35]
    assert verdict({"grouped": {}}) == {
        "usable": False,
        "text": "No verdict: trained before slips were counted as events.",
    }
