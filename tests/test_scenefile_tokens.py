"""The scanner's tokens: every number converted as ``float`` converts it (correctly
rounded), whether the scanner converts it itself or leaves it to numpy; what is and is
not a number or a command name; the text and line of each token from its offset."""
import re

import numpy as np
import pytest

import raycaster.scenefile_tokens as T
from raycaster.scenefile import NAMES
from raycaster.scenefile_tokens import Tokens

C_NUMBER = re.compile(rb"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _expected(tok: bytes) -> float:
    return float(tok) if C_NUMBER.fullmatch(tok) else np.nan


def _numbers(rng, n):
    """Decimal numbers of every shape: short and long mantissas, points anywhere,
    exponents small and large, leading and trailing zeros, signs."""
    out = []
    for _ in range(n):
        digits = "".join(rng.choice(list("0123456789"), int(rng.integers(1, 26))))
        if rng.random() < 0.3:
            digits = "0" * int(rng.integers(0, 4)) + digits + "0" * int(rng.integers(0, 25))
        p = int(rng.integers(0, len(digits) + 1))
        s = digits[:p] + ("." if rng.random() < 0.8 else "") + digits[p:]
        if rng.random() < 0.4:
            s += rng.choice(["e", "E"]) + rng.choice(["", "+", "-"]) + str(int(rng.integers(0, 40 if rng.random() < 0.8
                                                                                             else 400)))
        out.append(rng.choice(["", "-", "+"]) + s)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_numbers_are_those_float_reads_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    toks = _numbers(rng, 20_000)
    t = Tokens(" ".join(toks).encode(), NAMES)
    want = np.array([float(x) for x in toks])
    assert len(t) == len(toks)
    # bit for bit: the signs of zeros too
    assert np.array_equal(t.nums.view(np.uint64), want.view(np.uint64))


@pytest.mark.parametrize("interpreted", [False, True])
def test_the_scanners_exact_cases_and_its_edges(interpreted, monkeypatch):
    monkeypatch.setattr(T, "INTERPRETED_BYTES", 10**9 if interpreted else 0)
    toks = [b"9007199254740992", b"9007199254740993", b"9007199254740993e-5", b"1e22", b"1e23", b"123456789e-22",
            b"1e-23", b"0.1", b"-0", b"-0.0e5", b"0e999", b"1e999", b"-1e999", b"1e-999", b"4.9e-324", b"2.5e-324",
            b"1.7976931348623157e308", b"1234567890123456789", b"12345678901234567890", b"1." + b"0" * 40,
            b"0." + b"0" * 30 + b"1", b"1" + b"0" * 70, b"." + b"5" * 80, b"+.5", b"-5.", b"00012.5000"]
    t = Tokens(b"\n".join(toks), NAMES)
    want = np.array([float(x) for x in toks])
    assert np.array_equal(t.nums.view(np.uint64), want.view(np.uint64))


@pytest.mark.parametrize("tok", [b"inf", b"nan", b"-inf", b"infinity", b"1_000", b"0x10", b"1e", b"e5", b".", b"+",
                                 b"-", b"1e+", b"1.2.3", b"1e5e5", b"--1", b"1-", b"\xd9\xa3", b"1\x00", b"camera1",
                                 b"1camera", b"\xef\xbb\xbf1", b"+-1", b"1..", b"..1", b"1e1.5"])
def test_only_c_numbers_are_numbers(tok):
    t = Tokens(b"camera " + tok + b" end", NAMES)
    assert len(t) == 3 and np.isnan(t.nums[1]) and np.isnan(_expected(tok))
    assert t.code.tolist() == [NAMES.index("camera"), -1, NAMES.index("end")]


def test_random_bytes_tokenise_as_bytes_split_does():
    rng = np.random.default_rng(7)
    alphabet = np.frombuffer(b"0123456789+-.eE \t\n\r\x0b\x0c#x\x00_", np.uint8)
    for _ in range(200):
        data = alphabet[rng.integers(0, len(alphabet), int(rng.integers(0, 200)))].tobytes()
        t = Tokens(data, NAMES)
        # the comments as the format has them: a token beginning with '#' to the end of its line
        want = []
        for line in re.split(rb"(?:\r\n|\r|\n)", data):
            for w in line.split():
                if w.startswith(b"#"):
                    break
                want.append(w)
        assert [t.raw(i) for i in range(len(t))] == want
        got = t.nums
        exp = np.array([_expected(w) for w in want])
        assert np.array_equal(np.isnan(got), np.isnan(exp)) and np.array_equal(got[~np.isnan(got)], exp[~np.isnan(exp)])


def test_names_lines_and_text_come_from_the_offsets():
    data = "\ufeffcamera 1\r\n# a comment with sphere\rsphere\n\nmaterial x\u00e9 end".encode()
    t = Tokens(data, NAMES)
    assert [t.text(i) for i in range(len(t))] == ["camera", "1", "sphere", "material", "x\u00e9", "end"]
    assert [t.line(i) for i in range(len(t))] == [1, 1, 3, 5, 5, 5]
    assert t.code.tolist() == [NAMES.index("camera"), -1, NAMES.index("sphere"), NAMES.index("material"), -1,
                               NAMES.index("end")]
    assert t.is_zero(np.array([1])).tolist() == [False]
    assert Tokens(b"0 00 0", NAMES).is_zero(np.arange(3)).tolist() == [True, False, True]


@pytest.mark.parametrize("seed", range(3))
def test_a_small_file_scanned_by_the_scanners_python_code_gives_what_the_compiled_scan_gives(seed, monkeypatch):
    """Files under ``INTERPRETED_BYTES`` are scanned by the scanner's own Python code (no
    compiling on a first run): the same values bit for bit, codes and listed tokens."""
    rng = np.random.default_rng(seed)
    junk = [bytes(rng.choice(list(b"0123456789+-.eEx_#\x00\xd9"), int(rng.integers(1, 8)))) for _ in range(200)]
    words = [w.encode() for w in rng.choice(NAMES, 200)] + [x.encode() for x in _numbers(rng, 600)] + junk
    words = [words[i] for i in rng.permutation(len(words))]
    seps = [bytes(rng.choice(list(b" \t\n\r\x0b\x0c"), int(rng.integers(1, 3)))) for _ in words]
    data = b"".join(w + s for w, s in zip(words, seps, strict=True))
    got = []
    for limit in (0, 10**9):
        monkeypatch.setattr(T, "INTERPRETED_BYTES", limit)
        got.append(Tokens(data, NAMES))
    a, b = got
    assert len(a) == len(b) > 500
    assert np.array_equal(a.nums.view(np.uint64), b.nums.view(np.uint64))
    for f in ("code", "odd", "odd_at"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
