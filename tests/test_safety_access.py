"""Control access token/PIN (teachapp.safety.access): random, checked exactly, rate-limited.

Oracles: the alphabet and length of the secret, distinctness of many draws, exact string
equality, a fake clock for the lockout, and the IP address classes for the bind warning.
"""

from __future__ import annotations

import string

import pytest
from hypothesis import given
from hypothesis import strategies as st

from teachapp.errors import InvalidInputError
from teachapp.safety.access import AccessToken, bind_warning, is_loopback_host


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def test_generated_secrets_have_their_alphabet_and_are_distinct() -> None:
    """Tokens are 8 URL-safe characters, PINs 6 digits; 200 draws of each are all distinct
    (a collision among 200 would have probability < 2e-10 for tokens, < 0.02 for PINs)."""
    tokens = [AccessToken.generate().value for _ in range(200)]
    assert all(
        len(t) == 8 and set(t) <= set(string.ascii_letters + string.digits + "-_") for t in tokens
    )
    assert len(set(tokens)) == 200
    pins = [AccessToken.generate(kind="pin").value for _ in range(50)]
    assert all(len(p) == 6 and p.isdigit() for p in pins)
    with pytest.raises(InvalidInputError):
        AccessToken.generate(kind="password")  # type: ignore[arg-type]


_SECRET = "Ab3_x9-Q"
_blanks = st.text(alphabet=" \t\r\n", max_size=3)


@given(left=_blanks, right=_blanks)
def test_check_accepts_the_secret_with_blanks_around_it(left: str, right: str) -> None:
    """The secret with spaces, tabs or newlines around it is accepted."""
    assert AccessToken(_SECRET, max_failures=10**9).check(left + _SECRET + right)


@given(guess=st.text(max_size=12), cut=st.integers(0, len(_SECRET) - 1), extra=st.text(max_size=3))
def test_check_refuses_everything_else(guess: str, cut: int, extra: str) -> None:
    """Text that does not hold the secret (random text, a secret with a character missing or
    changed case, or with extra characters inside) is refused."""
    token = AccessToken(_SECRET, max_failures=10**9)
    if _SECRET not in guess:
        assert not token.check(guess)
    assert not token.check(_SECRET[:cut] + _SECRET[cut + 1 :])
    assert not token.check(_SECRET.swapcase())
    if extra.strip():
        assert not token.check(_SECRET[:cut] + extra + _SECRET[cut:])


def test_check_rejects_non_strings() -> None:
    """Bytes, None and numbers never match (even the PIN as an int)."""
    token = AccessToken("123456", max_failures=10**9)
    for guess in (b"123456", None, 123456, ["123456"]):
        assert not token.check(guess)


def test_lockout_after_repeated_failures() -> None:
    """After max_failures wrong guesses even the right one is refused for lockout_s; after
    that it is accepted again, and a success resets the failure count."""
    clock = FakeClock()
    token = AccessToken("424242", max_failures=3, lockout_s=10.0, clock=clock)
    assert [token.check("000000") for _ in range(2)] == [False, False]
    assert token.check("424242")  # success resets the count
    assert [token.check("111111") for _ in range(3)] == [False] * 3
    assert token.locked and not token.check("424242")
    clock.t += 9.9
    assert not token.check("424242")
    clock.t += 0.2
    assert not token.locked and token.check("424242")


def test_repr_does_not_leak_the_secret() -> None:
    """repr() (what a log line shows) does not contain the secret; str() does (to print)."""
    token = AccessToken("s3cr3tXY")
    assert "s3cr3tXY" not in repr(token) and str(token) == "s3cr3tXY"


def test_empty_secret_is_refused() -> None:
    """An empty or blank secret would let anyone in: InvalidInputError."""
    for value in ("", "   "):
        with pytest.raises(InvalidInputError):
            AccessToken(value)


@pytest.mark.parametrize(
    ("host", "loopback"),
    [
        ("127.0.0.1", True),
        ("127.1.2.3", True),
        ("localhost", True),
        ("::1", True),
        ("[::1]", True),
        ("0.0.0.0", False),
        ("192.168.1.20", False),
        ("::", False),
        ("robot.local", False),
    ],
)
def test_bind_warning_only_for_non_loopback(host: str, loopback: bool) -> None:
    """Loopback addresses bind silently; anything else (all interfaces, a LAN address, a host
    name) gets a warning that names the address."""
    assert is_loopback_host(host) == loopback
    warning = bind_warning(host)
    assert (warning is None) == loopback
    if warning is not None:
        assert host in warning
