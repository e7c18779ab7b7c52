"""Issue 18's account findings: log-ins rate-limited and audited, password rules, sessions
ended on a password change, one answer for a disabled account, scoped and expiring tokens."""

import pytest
from helpers import as_user, local_client

from prepare import auth
from prepare.api import create_app


def _fail(throttle, *keys: str) -> None:
    """One wrong password on ``keys``, counted as the app counts it (limits high enough that
    the test, not the lock, decides)."""
    from prepare.errors import Unauthorized

    with pytest.raises(Unauthorized), throttle.attempt(dict.fromkeys(keys, 10**6)):
        raise Unauthorized("a wrong password")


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


WRONG = "a wrong one!"


def _login(c, name, password):
    return c.post("/api/auth/login", json={"username": name, "password": password})


def test_a_one_time_password_never_holds_the_user_name(db, monkeypatch):
    """Schemathesis found it: user "0" could not be made when the random password held a 0."""
    drawn = iter(["x0y0z0w0q0r0s0t0", "Kp7vQx2mRt9wLz4n"])
    monkeypatch.setattr(auth.secrets, "token_urlsafe", lambda n: next(drawn))
    user, once = auth.create_user(db, "0", "lead")
    assert user["username"] == "0" and once == "Kp7vQx2mRt9wLz4n"


def test_the_demo_lead_is_made_whatever_its_random_password_holds(db, monkeypatch):
    """The demo lead's random password held "demo" about once in 36,000 first starts, and
    then the demo log-in answered 400 and the page sent the browser to the log-in page."""
    drawn = iter(["xxDemoxxxxxxxxxxxxxxxxxxxxxxxxxx", "Kp7vQx2mRt9wLz4nKp7vQx2mRt9wLz4n"])
    monkeypatch.setattr(auth.secrets, "token_urlsafe", lambda n: next(drawn))
    user = auth.demo_user(db)
    assert user["username"] == auth.DEMO_USER and user["role"] == "lead"
    assert auth.authenticate(db, auth.DEMO_USER, "Kp7vQx2mRt9wLz4nKp7vQx2mRt9wLz4n")


@pytest.mark.slow
def test_five_failed_logins_lock_that_user_from_that_address_and_are_audited(settings, db):
    auth.create_user(db, "fay", "annotator", password="first long secret")
    app = create_app(settings)
    c = local_client(app)
    for _ in range(5):
        assert _login(c, "fay", WRONG).status_code == 401
    locked = _login(c, "fay", "first long secret")
    assert locked.status_code == 429 and int(locked.headers["Retry-After"]) >= 1
    assert locked.json()["error"]["code"] == "too_many_attempts"
    failed = [e for e in auth.audit_entries(db) if e["action"] == "login failed"]
    assert len(failed) == 5 and failed[0]["actor"] == "fay"
    assert failed[0]["detail"]["client"] == "127.0.0.1"


@pytest.mark.slow
def test_guesses_from_one_address_lock_out_no_one_elsewhere(settings, db):
    """Issue 30 item 4: the victim from another address, and another user from the same
    address (a lab behind one proxy), still log in."""
    auth.create_user(db, "victim1", "annotator", password="first long secret")
    auth.create_user(db, "lead2", "lead", password="second long secret")
    app = create_app(settings)
    guesser = local_client(app)
    for _ in range(5):
        assert _login(guesser, "victim1", WRONG).status_code == 401
    elsewhere = local_client(app, client=("127.0.0.2", 1))
    assert _login(elsewhere, "victim1", "first long secret").status_code == 200
    sprayer = local_client(app, client=("127.0.0.3", 1))
    for k in range(5):
        assert _login(sprayer, f"made-up-{k}", WRONG).status_code == 401
    assert _login(sprayer, "lead2", "second long secret").status_code == 200


@pytest.mark.slow
def test_a_browser_that_logged_in_before_gets_in_while_its_user_is_guessed_at(settings, db):
    from prepare.api import _throttle

    auth.create_user(db, "vic", "annotator", password="first long secret")
    app = create_app(settings)
    mine = local_client(app)
    assert _login(mine, "vic", "first long secret").status_code == 200
    assert mine.cookies.get(_throttle.DEVICE_COOKIE)
    throttle = app.state.login_throttle
    for k in range(_throttle.FREE_USER):  # guesses from many addresses
        _fail(throttle, "user:vic", f"client:10.0.0.{k}", f"pair:vic|10.0.0.{k}")
    stranger = local_client(app, client=("127.0.0.9", 1))
    assert _login(stranger, "vic", "first long secret").status_code == 429
    assert _login(mine, "vic", "first long secret").status_code == 200
    forged = local_client(app, client=("127.0.0.9", 1))
    forged.cookies.set(_throttle.DEVICE_COOKIE, "abc.0123456789abcdef0123456789abcdef")
    assert _login(forged, "vic", "first long secret").status_code == 429


@pytest.mark.slow
def test_concurrent_guesses_get_no_more_password_checks_than_the_limit(settings, db, monkeypatch):
    import threading
    from concurrent.futures import ThreadPoolExecutor

    from prepare.api import _throttle

    auth.create_user(db, "ida", "annotator", password="first long secret")
    app = create_app(settings)
    real, checks, guard = auth._hasher, [0], threading.Lock()

    class Counting:
        def verify(self, *a):
            with guard:
                checks[0] += 1
            return real().verify(*a)

        def hash(self, *a):
            return real().hash(*a)

    monkeypatch.setattr(auth, "_hasher", Counting)
    c = local_client(app)
    with ThreadPoolExecutor(20) as pool:
        codes = list(pool.map(lambda _: _login(c, "ida", WRONG).status_code, range(40)))
    assert checks[0] == _throttle.FREE
    assert sorted(set(codes)) == [401, 429] and codes.count(401) == _throttle.FREE


@pytest.mark.slow
def test_the_old_password_of_a_password_change_is_throttled(settings, db):
    auth.create_user(db, "joe", "annotator", password="first long secret")
    c = local_client(create_app(settings))
    logged = _login(c, "joe", "first long secret").json()
    head = {"X-CSRF-Token": logged["csrf"]}
    body = {"old": WRONG, "new": "a brand new secret"}
    for _ in range(5):
        assert c.post("/api/auth/password", json=body, headers=head).status_code == 401
    body["old"] = "first long secret"
    assert c.post("/api/auth/password", json=body, headers=head).status_code == 429
    changes = [e for e in auth.audit_entries(db) if e["action"] == "password change failed"]
    assert len(changes) == 5


def test_each_failure_past_the_free_ones_doubles_the_lock():
    from prepare.api._throttle import FIRST_LOCK_S, FREE, LoginThrottle

    now = [1000.0]
    t = LoginThrottle(clock=lambda: now[0])
    for _ in range(FREE):
        _fail(t, "k")
    assert t.wait_s("k") == FIRST_LOCK_S
    now[0] += FIRST_LOCK_S
    assert t.wait_s("k") == 0
    _fail(t, "k")
    assert t.wait_s("k") == 2 * FIRST_LOCK_S
    now[0] += 15 * 60  # the window forgets
    assert t.wait_s("k") == 0


def test_a_spray_of_names_does_not_grow_the_throttle_past_its_window(monkeypatch):
    from prepare.api import _throttle

    monkeypatch.setattr(_throttle, "MAX_KEYS", 100)
    now = [0.0]
    t = _throttle.LoginThrottle(clock=lambda: now[0])
    for k in range(150):
        _fail(t, f"user:{k}")
    now[0] += 15 * 60 + 1
    _fail(t, "user:late")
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
