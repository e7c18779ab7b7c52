"""The password rules: long, varied, not the user name, not one of the most common."""

from __future__ import annotations

from prepare.errors import BadRequest

MIN_PASSWORD = 12
# Passwords of 12 or more characters that lead the leaked-password lists (shorter ones are
# refused by length already), compared in lower case; the rules of check_password do the rest.
COMMON_PASSWORDS = frozenset(
    (
        "123456789012",
        "1234567890123",
        "12345678901234",
        "123456789123",
        "1234567891011",
        "1q2w3e4r5t6y",
        "1qaz2wsx3edc",
        "zaq12wsxcde3",
        "qwertyuiopas",
        "qwertyuiop12",
        "qwerty123456",
        "123456qwerty",
        "qwertyuiop123",
        "asdfghjkl123",
        "asdfasdfasdf",
        "password1234",
        "password123!",
        "password12345",
        "passwordpassword",
        "p@ssw0rd1234",
        "iloveyou1234",
        "letmein12345",
        "welcome12345",
        "admin1234567",
        "administrator",
        "changeme1234",
        "abcdefghijkl",
        "abc123456789",
        "football1234",
        "baseball1234",
        "princess1234",
        "superman1234",
        "trustno1trustno1",
        "monkey123456",
        "dragon123456",
        "sunshine1234",
        "starwars1234",
        "correcthorsebatterystaple",
        "correct horse battery staple",
        "987654321098",
        "098765432109",
        "123123123123",
        "121212121212",
    )
)


def check_password(password: str, username: str) -> None:
    """At least 12 characters, at least 5 different ones, not the user name, not common."""
    why = None
    if len(password) < MIN_PASSWORD:
        why = f"needs at least {MIN_PASSWORD} characters"
    elif len(set(password)) < 5:
        why = "needs at least 5 different characters"
    elif username and username.lower() in password.lower():
        why = "must not contain the user name"
    elif password.lower() in COMMON_PASSWORDS:
        why = "is one of the most common passwords"
    if why:
        raise BadRequest(f"the password {why}", rule=why)
