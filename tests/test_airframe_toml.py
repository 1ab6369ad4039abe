"""pil-fw in C reads an airframe file (--airframe FILE: an [airframe] table or a vehicle file's
[table1] and [rotor]) as pil-fw in Python does: the same verdict on every file, the same float32
values when it flies, the same exit status and the same one line when it refuses. The expected
verdict is always the Python one (mavhil.airframes.load on tomllib, through firmware_stub's
main), never the C's.

- explicit cases, one or more per weakness the C's earlier line reader had (each failed against
  it: it flew files tomllib refuses, missed quoted keys and TOML's number forms, and read a
  string's or an inline table's lines as the file's);
- a differential test: files drawn from a small grammar of valid and near-miss TOML lines
  (duplicates, quoted and dotted keys, sub-tables, underscores, integers, inf and nan, junk after
  a value, a header without its ``]``, garbage inside and outside the tables pil-fw reads,
  multi-line strings and arrays, CRLF, bytes that are not UTF-8), each read by both.

Both are run with ``--check-config`` (read the configuration, print the airframe, exit): Python
in this process, C as the executable. Examples: PIL_AIRFRAME_EXAMPLES (default 300).
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fake_autopilot import pil_fw_program
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from firmware_stub import main as pil_fw
from mavhil.airframes import FIELDS, KNOWN

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = int(os.environ.get("PIL_AIRFRAME_EXAMPLES", "300"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 300,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def c_exe() -> str:
    """pil-fw in C built from this tree, or the executable PIL_AIRFRAME_C_EXE names (to hold
    another build, an older reader, to the same cases)."""
    return os.environ.get("PIL_AIRFRAME_C_EXE") or pil_fw_program("c")[0]


def python_reads(path: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = pil_fw.main(["--check-config", "--airframe", str(path)])
    return code, out.getvalue(), err.getvalue()


def c_reads(exe: str, path: Path) -> tuple[int, str, str]:
    proc = subprocess.run([exe, "--check-config", "--airframe", str(path)], capture_output=True,
                          timeout=20)
    return proc.returncode, proc.stdout.decode(), proc.stderr.decode(errors="replace")


def _flown(text: str) -> dict:
    return {k: np.float32(v) for k, v in tomllib.loads(text)["airframe"].items()}


def same_verdict(exe: str, path: Path) -> tuple[int, str, str]:
    """Both pil-fw read ``path``: the same exit status; flown, the same float32 of every field;
    refused, the same one line. Python's verdict is returned."""
    py, c = python_reads(path), c_reads(exe, path)
    what = path.read_bytes()
    assert c[0] == py[0], (what, py, c)
    if py[0] == 0:
        assert _flown(c[1]) == _flown(py[1]), (what, py, c)
        assert c[2] == ""
    else:
        assert py[0] == 2 and c[1] == "", (what, py, c)
        assert c[2] == py[2], (what, py, c)
        assert len(py[2].splitlines()) == 1 and str(path) in py[2], py
    return py


# ---------------------------------------------------------------- the explicit cases

def _airframe(**values) -> str:
    """An [airframe] table of the paper's quadrotor, with ``values`` (TOML text) in place."""
    base = {"mass": "1.72", "arm": "0.225", "jxx": "0.0232", "jyy": "0.0249", "jzz": "0.0342",
            "g": "9.81", "ct": "1.1525e-5", "cd": "5.7625e-7", "omega_max": "1100.0"}
    return "[airframe]\n" + "".join(f"{k} = {v}\n" for k, v in (base | values).items())


PAPER_QUAD = (ROOT / "mavhil" / "vehicles" / "paper-quad.toml").read_text()


def _vehicle(extra: str = "", *, replace: tuple[str, str] | None = None) -> str:
    """The shipped paper-quad vehicle file, one line replaced, text added at its end."""
    text = PAPER_QUAD
    if replace:
        assert replace[0] in text
        text = text.replace(replace[0], replace[1], 1)
    return text + extra


# name -> (file text, Python's verdict: None flies, else a part of its refusal). Each of these
# failed against the C line reader this file was written for (fw_app.c before fw_toml.c).
REGRESSIONS = {
    # it flew files tomllib calls invalid
    "duplicate-key": (_airframe() + "mass = 2.0\n", "Cannot overwrite a value (at line 11"),
    "duplicate-key-in-vehicle": (_vehicle(replace=("g = 9.81 ", "g = 9.81\ng = 9.8 ")),
                                 "Cannot overwrite a value"),
    "duplicate-header": (_airframe() + "[airframe]\n", "Cannot declare ('airframe',) twice"),
    "duplicate-skipped-header": (_vehicle("[drag]\n"), "Cannot declare ('drag',) twice"),
    "header-without-bracket": (_vehicle("[extra\nx = 1\n"),
                               "Expected ']' at the end of a table declaration"),
    "garbage-in-skipped-table": (_vehicle("garbage\n"), "Expected '=' after a key"),
    "garbage-statement-in-skipped-table": (_vehicle("%% garbage\n"), "Invalid statement"),
    "junk-after-skipped-value": (_vehicle(replace=("k_x = 0.1", "k_x = 0.1 junk")),
                                 "Expected newline or end of document after a statement"),
    "junk-after-header": (_airframe().replace("[airframe]", "[airframe] junk"),
                          "Expected newline or end of document after a statement"),
    "unterminated-string-in-skipped-table": (_vehicle("[notes]\nname = \"paper\n"),
                                             "Illegal character '\\n'"),
    "not-utf-8-in-a-comment": (_vehicle().encode() + b"# \xff\n",
                               "not UTF-8 (invalid start byte"),
    "control-character-in-a-comment": (_airframe() + "# \x01\n", "Found invalid character"),
    "lone-cr": (_airframe().replace("g = 9.81\n", "g = 9.81\r"),
                "Expected newline or end of document after a statement"),
    # TOML it did not read, or read wrong
    "quoted-key": (_airframe().replace("mass =", '"mass" ='), None),
    "literal-quoted-key": (_airframe().replace("arm =", "'arm' ="), None),
    "escaped-quoted-key": (_airframe().replace("mass =", '"\\u006dass" ='), None),
    "underscores": (_airframe(omega_max="1_100.0", mass="1_72e-2"), None),
    "integer-with-underscores": (_airframe(omega_max="1_100"), None),
    "octal-and-binary-integers": (_airframe(omega_max="0o2114", g="0b1010"), None),
    "inf": (_airframe(mass="inf"), "airframe.mass must be a positive finite number, got inf"),
    "nan": (_airframe(jxx="-nan"), "airframe.jxx must be a positive finite number, got nan"),
    "negative": (_airframe(mass="-1.72"), "airframe.mass must be a positive finite number, got "
                                          "-1.72"),
    "first-bad-field-in-field-order": (_airframe(mass="0").replace("[airframe]\n",
                                                                    "[airframe]\ng = -1\n")
                                       .replace("g = 9.81\n", ""),
                                       "airframe.mass must be a positive finite number, got 0"),
    "beyond-float32": (_airframe(ct="1e39"), "airframe.ct must be within float32's range"),
    "a-string": (_airframe(mass='"1.72"'), "airframe.mass must be a positive finite number, "
                                           "got a string"),
    "a-boolean": (_airframe(mass="true"), "got a boolean"),
    "hash-in-a-quoted-key": (_airframe() + '"ma#ss" = 1.0\n',
                             "airframe.ma#ss: unknown key"),
    "dotted-field": (_vehicle(replace=("mass = 1.72 ", "mass.kg = 1.72 ")),
                     "table1.mass must be a positive finite number, got a table"),
    "sub-table-of-a-field": (_airframe().replace("mass = 1.72\n", "") + "[airframe.mass]\n",
                             "airframe.mass must be a positive finite number, got a table"),
    "multi-line-string-holding-a-header": (_vehicle('[notes]\ntext = """\n[airframe]\nmass = '
                                                    '2.0\n"""\n'), None),
    "literal-string-holding-a-header": (_vehicle("[notes]\ntext = '''\n[table1]\nmass = 2.0\n"
                                                 "'''\n"), None),
    "missing-airframe-field": (_airframe().replace("cd = 5.7625e-7\n", ""),
                               "the airframe has no airframe.cd"),
    # an airframe table that is not an [airframe] header, in a vehicle file: read alone
    "inline-airframe-table": ("airframe = {" + ", ".join(
        f"{k} = {v!r}" for k, v in tomllib.loads(_airframe(mass="2.5"))["airframe"].items())
                              + "}\n" + PAPER_QUAD, None),
    "dotted-airframe-keys": ("".join(f"airframe.{k} = {v!r}\n" for k, v in tomllib.loads(
        _airframe(mass="2.5"))["airframe"].items()) + PAPER_QUAD, None),
}
# Agreements the C kept through the change: the same files, flown or refused alike.
KEPT = {
    "airframe-beside-vehicle-tables": (_vehicle("\n" + _airframe(mass="2.5")), None),
    "airframe-beside-vehicle-tables-is-checked-alone": (_vehicle("\n" + _airframe(mass="2.5")
                                                                 + "masss = 1\n"),
                                                        "airframe.masss: unknown key"),
    "vehicle-with-an-unknown-key-beside-airframe": (
        _vehicle(replace=("g = 9.81 ", "g = 9.81\ngg = 1.0 ")) + "\n" + _airframe(), None),
    "array-of-airframe-tables-is-not-a-table": (_vehicle("[[airframe]]\nmass = 1.0\n"), None),
    "integers": (_airframe(mass="2", omega_max="1100"), None),
    "plus-sign-and-exponent": (_airframe(mass="+1.72", g="981E-2"), None),
    "hexadecimal-integer": (_airframe(omega_max="0x44C"), None),
    "multi-line-array-in-a-skipped-table": (
        _vehicle("[notes]\nxs = [\n  1.0,  # one\n  2.0,\n]\n"), None),
    "inline-table-in-a-skipped-table": (
        _vehicle("[notes]\nt = {a = 1, b = [1, 2], c = {d = 'x'}}\n"), None),
    "crlf": (_airframe().replace("\n", "\r\n"), None),
    "unknown-key": (_airframe() + "masss = 1.0\n", "airframe.masss: unknown key"),
    "neither": ("[table1]\nmass = 1.0\n", "neither an [airframe] table nor a vehicle's"),
}


@pytest.mark.parametrize("name", [*REGRESSIONS, *KEPT])
def test_c_reads_this_airframe_file_as_python_does(c_exe, tmp_path, name):
    text, refused = (REGRESSIONS | KEPT)[name]
    path = tmp_path / f"{name}.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = same_verdict(c_exe, path)
    if refused is None:
        assert code == 0, err
    else:
        assert code == 2 and refused in err, err


def test_check_config_prints_the_airframe_both_fly(c_exe, tmp_path):
    """--check-config: the airframe flown as an [airframe] file, read back as the same numbers
    (C: the float32 it flies, in the fewest digits that give it again)."""
    path = tmp_path / "af.toml"
    path.write_text(_airframe())
    py, c = python_reads(path), c_reads(c_exe, path)
    assert py[0] == c[0] == 0
    assert py[1].splitlines()[0] == c[1].splitlines()[0] == "[airframe]"
    assert list(tomllib.loads(c[1])["airframe"]) == list(FIELDS)
    assert "omega_max = 1100.0" in c[1] and "mass = 1.72" in c[1]
    again = tmp_path / "again.toml"
    again.write_text(c[1])
    assert _flown(c_reads(c_exe, again)[1]) == _flown(c[1]) == _flown(py[1])


def test_the_c_takes_the_airframe_fields_from_the_generated_contract():
    """fw_app.c types no field name: FW_AIRFRAME_FIELDS and FW_AIRFRAME_OFFSETS (where each is
    in fw_airframe) come from mavhil.airframes through firmware/gen_params.py."""
    from firmware import gen_params

    contract = gen_params.render()[gen_params.CONTRACT]
    offsets = next(ln for ln in contract.splitlines() if ln.startswith("#define "
                                                                       "FW_AIRFRAME_OFFSETS"))
    assert offsets.endswith("{" + ", ".join(f"offsetof(fw_airframe, {k})" for k in FIELDS) + "}")
    app = (ROOT / "firmware" / "endpoint" / "fw_app.c").read_text()
    for field in ("mass", "omega_max", "jxx"):
        assert f'"{field}"' not in app, field


# ---------------------------------------------------------------- the differential test

BARE = st.sampled_from(["mass", "arm", "jxx", "g", "ct", "omega_max", "inertia", "masss", "x",
                        "k_x", "1", "-", "a-b"])
_POSITIVE = st.floats(min_value=1e-4, max_value=1e5, allow_nan=False)


@st.composite
def numbers(draw, clean: bool = False) -> str:
    """A value's text: clean, a positive number in one of TOML's forms; else also another
    number, another type or something that is not TOML."""
    kinds = ["repr"] * 6 + ["int", "underscores", "exponent", "sign", "radix"]
    if not clean:  # first: the likelier, as hypothesis draws
        kinds = ["edge", "other", "bad", "special"] * 2 + kinds
    kind = draw(st.sampled_from(kinds))
    x = draw(_POSITIVE)
    if kind == "repr":
        return repr(x)
    if kind == "int":
        return str(draw(st.integers(min_value=1 if clean else -3, max_value=10**7)))
    if kind == "underscores":
        digits = str(draw(st.integers(min_value=10, max_value=10**9)))
        cut = draw(st.integers(min_value=1, max_value=len(digits) - 1))
        sep = "_" if clean else draw(st.sampled_from(["_", "_", "__"]))
        frac = draw(st.sampled_from(["", ".5", ".2_5", ".0e-1", "e1_0"]
                                    + ([] if clean else ["._5", "_.5"])))
        return digits[:cut] + sep + digits[cut:] + frac
    if kind == "exponent":
        m = draw(st.sampled_from(["1", "1.5", "2", "9.81"] + ([] if clean else ["0", "-1"])))
        e = draw(st.sampled_from(["e5", "E-3", "e+05", "e0", "e-45", "e38"] + ([] if clean else [
            "e", "e-", "e45", "e39", "e-46", "e400", "e1.5"])))
        return m + e
    if kind == "sign":
        return draw(st.sampled_from(["+"] if clean else ["+", "-", "++", "+-"])) + repr(x)
    if kind == "radix":
        return draw(st.sampled_from(["0x44C", "0o2114", "0b1010", "0x1_F"] + ([] if clean else [
            "0x_44C", "0X44C", "0xg", "0o8", "0b2", "0x0", "0x" + "F" * 40, "0b1__0"])))
    if kind == "special":
        return draw(st.sampled_from(["inf", "+inf", "-inf", "nan", "+nan", "-nan", "infinity",
                                     "NaN", "Inf"]))
    if kind == "edge":
        return draw(st.sampled_from(["0", "0.0", "-0.0", "+0", "-0", "3.4028235e38",
                                     "3.4028236e38", "1.4e-45", "7e-46", "1e-320",
                                     "1" + "0" * 39, "1" + "0" * 320, "16777217",
                                     "0.30000000000000004", "1.00000005960464477539",
                                     "-1.5e-7", "-123456789012345678", "-2.5e+300"]))
    if kind == "bad":
        return draw(st.sampled_from(["01", "1.", ".5", "1_", "_1", "1.e5", "1,0", "1 0", "",
                                     "1.2.3", "0x", "- 1", "--1", "1e+", "+", "00.5"]))
    return draw(st.sampled_from([
        '"1.5"', "'1.5'", "true", "false", "1979-05-27", "1979-05-27T07:32:00Z",
        "1979-05-27 07:32:00.999+01:00", "07:32:00", "2023-02-29", "2024-02-29", "0000-01-01",
        "[1.0]", "[]", "{}", "{a = 1.0}", "[1.0, 2.0,]", '"""1.5"""', "'" * 3 + "1.5" + "'" * 3,
        '"\\x41"', '"\\uD800"', '"\\u00e9"', "[1, [2, {a = 3}]]", "{a = 1,}", "{a = 1, a = 2}",
        "{a.b = 1, a.c = 2}", "[1 2]", "trueish", "1979-05-27T25:00:00", "1979-05-27T07:32",
        '"a"b', "{a = {b = 1}, a.c = 2}", "[\n1,\n# c\n2]"]))


@st.composite
def keys(draw, name: str | None = None, clean: bool = False) -> str:
    name = name or draw(BARE)
    forms = ["bare"] * 5 + ["basic", "literal", "escaped"]
    if not clean:
        forms += ["dotted", "spaced", "quoted-dotted", "invalid"]
    form = draw(st.sampled_from(forms))
    if form == "basic":
        return f'"{name}"'
    if form == "literal":
        return f"'{name}'"
    if form == "escaped":
        return '"' + "".join(f"\\u{ord(c):04x}" if i == 0 else c for i, c in enumerate(name)) + '"'
    if form == "dotted":
        return f"{name}.{draw(BARE)}"
    if form == "spaced":
        return f"{name} . {draw(BARE)}"
    if form == "quoted-dotted":
        return f'"{name}".x'
    if form == "invalid":
        return draw(st.sampled_from([f"{name}!", f'"{name}', "", "é", '"é"', f"{name} {name}",
                                     f'"{name}\\q"', f"{name}..x", f"'{name}\n'"]))
    return name


@st.composite
def pairs(draw, name: str | None = None, clean: bool = False, clean_value: bool = False) -> str:
    """key = value: clean, in TOML's forms; else also near misses (clean_value: of the key and
    the rest of the line only)."""
    key = draw(keys(name, clean))
    eq = draw(st.sampled_from([" = ", "=", " =\t", "  =  "]
                              + ([] if clean else [" ", " == ", ": "])))
    trailer = draw(st.sampled_from(["", "", " # kg", "\t# c"] + ([] if clean else [
        "#", " junk", " 1", ",", " #\x01", " # é", "]", "\t"])))
    return f"{key}{eq}{draw(numbers(clean or clean_value))}{trailer}"


TABLES = ["airframe", "table1", "rotor", "friction", "drag", "limits", "notes"]


@st.composite
def headers(draw, name: str | None = None, clean: bool = False) -> str:
    t = name or draw(st.sampled_from(TABLES))
    forms = [f"[{t}]"] * 6 + [f"[ {t} ]", f'["{t}"]', f"['{t}']", f"[{t}] # c"]
    if not clean:
        forms += [f"[{t}", f"[{t}]]", f"[{t}] junk", f"[[{t}]]", f"[{t}.sub]", f"[{t} . sub]",
                  f'[{t}."mass"]', "[]", f"[{t}.]", f"[{t}.mass]", f"[{t}.x.y]"]
    return draw(st.sampled_from(forms))


CLEAN_LINES = st.sampled_from([
    "", "# a comment", "   ", "\t# tabbed", 'name = "quad"', "version = 2",
    "xs = [\n  1.0,\n  2.0,  # two\n]", 's = """\nline\n[airframe]\nmass = 1\n"""',
    "s = '''\n[table1]\n'''", "t = {a = 1, b = [1, 2]}", 'k = "tab\there"', 'k = "a # b"',
    "[[arr]]\nv = 1", "when = 1979-05-27T07:32:00Z", 'm = """a\\\n   b"""', "n = '''a''''",
    'q = """a""""', "e = '\\e'"])
OTHER_LINES = st.one_of(CLEAN_LINES, st.sampled_from([
    "garbage", "= 1", "k =", "k = 1 = 2", "a.b.c = 1", "t = {a = 1,}", "t = {\n}",
    "k = 'unterminated", 'k = "ctrl\x01"', "\ufeffk = 1", "é = 1", '"é" = 1', "k = [1, 2",
    "[[arr]]", "x = 1\nx = 2", "airframe = 1", "table1.mass = 1.0", "airframe.mass = 2.0",
    "rotor = {}", 'e = "\\e"', "k = 1979-05-27", "a = [1]\n[[a]]", "a = {}\n[a]",
    "[a]\n[a.b]\n[a]", "[[a]]\n[a]", "a.b = 1\n[a]", "[a.b]\n[a]\nb = 1",
    "[[a]]\nb = [1]\n[[a.b]]", "x.y = 1\nx = 2", 's = """\nno end', "k = '''a\x01'''",
    'u = "\\U0011FFFF"', "@ = 1"]))


@st.composite
def documents(draw) -> bytes:
    """A file of sections (a header and its lines): a whole airframe or vehicle in the forms
    TOML allows, or neither, then up to three lines of the grammar added, repeated, removed or
    swapped in (a near-miss pair, value, header or other statement)."""
    layout = draw(st.sampled_from(["airframe", "vehicle", "vehicle", "both", "neither", "inline",
                                   "dotted"]))
    root = draw(st.lists(CLEAN_LINES, max_size=2))
    fields = {k: draw(numbers(clean=True)) for k in FIELDS}
    if layout == "inline":
        root.append("airframe = {" + ", ".join(f"{k} = {v}" for k, v in fields.items()) + "}")
    elif layout == "dotted":
        root += [f"airframe.{k} = {v}" for k, v in fields.items()]
    names = {"airframe": ["airframe"], "both": ["table1", "rotor", "airframe"],
             "neither": ["table1"]}.get(layout, ["table1", "rotor"])
    names += draw(st.lists(st.sampled_from(["friction", "drag", "notes"]), max_size=2,
                           unique=True))
    sections: list[list] = [[None, root, [None] * len(root)]]  # header, lines, field of each
    for name in draw(st.permutations(names)):
        held = [k for k in KNOWN.get(name, ("k_x", "c")) if k in FIELDS or draw(st.booleans())]
        held = draw(st.permutations(held))
        sections.append([draw(headers(name, clean=True)),
                         [draw(pairs(k, clean=True)) for k in held], held])
    for _ in range(draw(st.sampled_from([1, 0, 2, 0, 1, 3]))):
        what = draw(st.sampled_from(["value", "value", "value", "typo", "pair", "other", "other",
                                     "repeat", "drop", "header", "section"]))
        section = draw(st.sampled_from([s for s in sections if any(s[2])] if what == "value"
                                       and any(any(s[2]) for s in sections) else sections))
        header, lines, held = section
        at = draw(st.integers(min_value=0, max_value=len(lines)))
        if what == "value" and any(held):  # a field's value, or the whole of its line
            at = draw(st.sampled_from([i for i, k in enumerate(held) if k]))
            lines[at] = draw(st.sampled_from([f"{draw(keys(held[at], clean=True))} = "
                                              f"{draw(numbers())}", draw(pairs(held[at]))]))
        elif what in ("pair", "typo", "other") or (what == "repeat" and lines):
            lines.insert(at, draw(pairs()) if what == "pair" else draw(OTHER_LINES)
                         if what == "other" else draw(st.sampled_from(lines)) if what == "repeat"
                         else draw(pairs(draw(st.sampled_from(["masss", "omega_maxx", "x",
                                                                "inertia", "Mass"])), clean=True)))
            held.insert(at, None)
        elif what == "drop" and lines:
            del lines[min(at, len(lines) - 1)], held[min(at, len(held) - 1)]
        elif what == "header" and header:
            section[0] = draw(headers(header.strip("[] #c'\"")))
        else:
            sections.append([draw(headers()), draw(st.lists(pairs(), max_size=2)), []])
    text = "\n".join(line for header, lines, _ in sections
                     for line in ([header] if header else []) + lines)
    text += draw(st.sampled_from(["\n", "\n", ""]))
    ends = draw(st.sampled_from(["lf"] * 9 + ["crlf"]))  # the first the likelier, as drawn
    if ends == "crlf":
        text = text.replace("\n", "\r\n")
    data = text.encode()
    assume(len(data) < 4000)  # pil-fw in C reads files of up to 4095 bytes
    if draw(st.sampled_from(["utf-8"] * 29 + ["not"])) == "not":
        at = draw(st.sampled_from(range(len(data) + 1)))
        data = data[:at] + draw(st.sampled_from([b"\xff", b"\xe0\x80", b"\xc3", b"\xed\xa0\x80",
                                                 b"\xf4\x90\x80\x80", b"\x00"])) + data[at:]
    return data


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("airframes")


@SETTINGS
@given(doc=documents())
def test_c_reads_every_file_of_the_grammar_as_python_does(c_exe, folder, doc):
    path = folder / "airframe.toml"
    path.write_bytes(doc)
    same_verdict(c_exe, path)
