"""Issue 18's account findings: log-ins rate-limited and audited, password rules, sessions
ended on a password change, one answer for a disabled account, scoped and expiring tokens."""

import pytest
from helpers import as_user, local_client

from prepare import auth
from prepare.api import create_app

# -- 8. password handling ----------------------------------------------------------------


@pytest.mark.parametrize(
    "weak, why",
    [
        ("aaaaaaaaaa", "at least 12 characters"),
        ("aaaaaaaaaaaaaaaa", "5 different characters"),
        ("carol's password", "user name"),
        ("Password1234", "most common"),
        ("correct horse battery staple", "most common"),
    ],
)
def test_weak_passwords_are_refused(db, weak, why):
    from prepare.errors import BadRequest

    with pytest.raises(BadRequest, match=why):
        auth.create_user(db, "carol", "annotator", password=weak)


@pytest.mark.slow
def test_a_disabled_account_answers_as_a_wrong_password(settings, db):
    user, _ = auth.create_user(db, "dora", "annotator", password="a long secret of d")
    auth.update_user(db, user["id"], disabled=True)
    c = local_client(create_app(settings))
    right = c.post("/api/auth/login", json={"username": "dora", "password": "a long secret of d"})
    wrong = c.post("/api/auth/login", json={"username": "dora", "password": "not the secret!"})
    assert right.status_code == wrong.status_code == 401
    assert right.json() == wrong.json()


@pytest.mark.slow
def test_a_password_change_ends_the_other_sessions_and_lists_the_tokens(settings, db):
    auth.create_user(db, "eve", "annotator", password="my first long secret")
    app = create_app(settings)
    here, there = local_client(app), local_client(app)
    login = {"username": "eve", "password": "my first long secret"}
    csrf = here.post("/api/auth/login", json=login).json()["csrf"]
    there.post("/api/auth/login", json=login)
    made = here.post(
        "/api/auth/tokens", json={"name": "bridge"}, headers={"X-CSRF-Token": csrf}
    ).json()
    r = here.post(
        "/api/auth/password",
        headers={"X-CSRF-Token": csrf},
        json={"old": "my first long secret", "new": "my second long secret"},
    )
    assert r.status_code == 200 and [t["name"] for t in r.json()["tokens"]] == ["bridge"]
    assert here.get("/api/runs").status_code == 200  # this session goes on
    assert there.get("/api/runs").status_code == 401  # the other one ended
    robot = local_client(app, headers={"Authorization": f"Bearer {made['token']}"})
    assert robot.get("/api/runs").status_code == 200  # listed, for eve to revoke


# -- 7. log-ins are rate-limited and audited ---------------------------------------------


@pytest.mark.slow
def test_five_failed_logins_lock_the_user_and_the_client_and_are_audited(settings, db):
    auth.create_user(db, "fay", "annotator", password="first long secret")
    auth.create_user(db, "gil", "annotator", password="second long secret")
    app = create_app(settings)
    c = local_client(app)
    for _ in range(5):
        assert (
            c.post(
                "/api/auth/login", json={"username": "fay", "password": "a wrong one!"}
            ).status_code
            == 401
        )
    locked = c.post("/api/auth/login", json={"username": "fay", "password": "first long secret"})
    assert locked.status_code == 429 and int(locked.headers["Retry-After"]) >= 1
    assert locked.json()["error"]["code"] == "too_many_attempts"
    # the same client trying another user is locked too; another client for gil is not
    gil = {"username": "gil", "password": "second long secret"}
    fay = {"username": "fay", "password": "first long secret"}
    assert c.post("/api/auth/login", json=gil).status_code == 429
    other = local_client(app, client=("127.0.0.2", 1))
    assert other.post("/api/auth/login", json=gil).status_code == 200
    assert other.post("/api/auth/login", json=fay).status_code == 429
    failed = [e for e in auth.audit_entries(db) if e["action"] == "login failed"]
    assert len(failed) == 5 and failed[0]["actor"] == "fay"
    assert failed[0]["detail"]["client"] == "127.0.0.1"


def test_each_failure_past_the_free_ones_doubles_the_lock():
    from prepare.api._throttle import FIRST_LOCK_S, FREE, LoginThrottle

    now = [1000.0]
    t = LoginThrottle(clock=lambda: now[0])
    for _ in range(FREE):
        t.failed("k")
    assert t.wait_s("k") == FIRST_LOCK_S
    now[0] += FIRST_LOCK_S
    assert t.wait_s("k") == 0
    t.failed("k")
    assert t.wait_s("k") == 2 * FIRST_LOCK_S
    now[0] += 15 * 60  # the window forgets
    assert t.wait_s("k") == 0
    t.succeeded("k")


def test_a_spray_of_names_does_not_grow_the_throttle_past_its_window(monkeypatch):
    from prepare.api import _throttle

    monkeypatch.setattr(_throttle, "MAX_KEYS", 100)
    now = [0.0]
    t = _throttle.LoginThrottle(clock=lambda: now[0])
    for k in range(150):
        t.failed(f"user:{k}")
    now[0] += 15 * 60 + 1
    t.failed("user:late")
    assert len(t._fails) == 1


@pytest.mark.slow
def test_at_most_two_argon2_verifications_run_at_once(db, monkeypatch):
    import threading
    import time as _time

    auth.create_user(db, "hal", "annotator", password="third long secret")
    real = auth._hasher
    busy, most, guard = [0], [0], threading.Lock()

    class Counting:
        def __getattr__(self, name):
            def call(*a, **kw):
                with guard:
                    busy[0] += 1
                    most[0] = max(most[0], busy[0])
                try:
                    _time.sleep(0.05)
                    return getattr(real(), name)(*a, **kw)
                finally:
                    with guard:
                        busy[0] -= 1

            return call

    monkeypatch.setattr(auth, "_hasher", Counting)
    path = db.conn.execute("PRAGMA database_list").fetchone()[2]

    def one():
        from pathlib import Path

        from prepare.db import connect
        from prepare.settings import Settings as S

        own = connect(S(data_dir=Path(path).parent))
        try:
            auth.authenticate(own, "hal", "third long secret")
        finally:
            own.close()

    threads = [threading.Thread(target=one) for _ in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert most[0] == 2


def test_api_tokens_have_a_scope_and_an_expiry(settings, db, items_run):
    as_user(settings, "lead", "boss")  # makes the user
    boss = auth.get_user(db, "boss")
    app = create_app(settings)

    def with_token(scope, days=None):
        _, t = auth.new_token(db, boss["id"], scope, scope=scope, expires_days=days)
        return local_client(app, headers={"Authorization": f"Bearer {t}"})

    read, annotate, full = with_token("read"), with_token("annotate"), with_token("full")
    label = {"item_id": 1, "verdict": "no_slip"}
    assert read.get("/api/runs").status_code == 200
    r = read.post("/api/labels", json=label)
    assert r.status_code == 403 and "scope is 'read'" in r.json()["error"]["message"]
    assert annotate.post("/api/labels", json=label).status_code == 201
    assert annotate.post("/api/train", json={}).status_code == 403
    assert annotate.post("/api/auth/tokens", json={"name": "wider"}).status_code == 403
    assert (
        full.post(
            "/api/auth/tokens", json={"name": "x", "scope": "read", "expires_days": 1}
        ).status_code
        == 201
    )
    soon = with_token("full", days=1)
    db.execute("UPDATE api_tokens SET expires_at = 1 WHERE name = 'full' AND expires_at > 0")
    assert soon.get("/api/runs").status_code == 401  # expired
    assert full.get("/api/runs").status_code == 200  # no expiry


def test_a_taken_user_name_is_a_conflict_told_by_the_table_not_the_message(db):
    from prepare.errors import Conflict

    auth.create_user(db, "frank", "annotator", password="a long secret of f")
    with pytest.raises(Conflict, match="user 'frank' exists already"):
        auth.create_user(db, "frank", "lead", password="another long secret")
    # another integrity failure is not passed off as a taken name
    db.execute(
        "CREATE TRIGGER no_bobs BEFORE INSERT ON users WHEN NEW.username = 'bob' "
        "BEGIN SELECT RAISE(ABORT, 'UNIQUE in a message, not a unique constraint'); END"
    )
    with pytest.raises(Exception) as caught:
        auth.create_user(db, "bob", "annotator", password="a long secret of b")
    assert not isinstance(caught.value, Conflict)
