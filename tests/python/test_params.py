"""Parameter files: Table 1 loads as printed; bad or incomplete files are refused naming the key."""
import re
from pathlib import Path

import pytest

from plant_sim.physics.params import PARAMS_DIR, ParamsError, load_params

SEED_TEXT = (PARAMS_DIR / "seed.toml").read_text()


def test_seed_is_table_1_as_printed():
    p = load_params("seed")
    v, a = p.vehicle, p.actuator
    assert (v.ms, v.mu, v.bs, v.bt, v.ks, v.kt) == (450.0, 60.0, 3000.0, 400.0, 20000.0, 2.3e6)
    assert (a.Ps, a.P0, a.beta, a.leakage, a.kc, a.kq) == (210e5, 3e5, 1.369e9, 1e-9, 9.434e-11, 1.149)
    assert (a.Ap, a.V, a.ka, a.ksv, a.kas) == (1.35e-3, 3.429e-4, 4.0, 1.207e-5, 0.7)
    assert p.name == "seed"


def test_variant_differs_only_in_leakage():
    seed, low = load_params("seed"), load_params("low_leak")
    assert low.vehicle == seed.vehicle
    diff = {k for k in vars(seed.actuator) if getattr(seed.actuator, k) != getattr(low.actuator, k)}
    assert diff == {"leakage"}


def test_path_and_name_resolve_to_same(tmp_path):
    assert load_params(PARAMS_DIR / "seed.toml") == load_params("seed")


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return f


def _replace_line(key: str, new: str | None) -> str:
    pat = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    assert pat.search(SEED_TEXT), key
    return pat.sub(lambda _: new if new is not None else "", SEED_TEXT, count=1)


@pytest.mark.parametrize("key, table", [("kq", "actuator"), ("ms", "vehicle"),
                                        ("noise_force", "sensors"), ("k_stop", "actuator")])
def test_missing_key_named(tmp_path, key, table):
    with pytest.raises(ParamsError, match=rf"missing key '{table}\.{key}'"):
        load_params(_write(tmp_path, _replace_line(key, None)))


def test_unknown_key_named(tmp_path):
    text = SEED_TEXT.replace("[vehicle]\n", "[vehicle]\nmass_typo = 3.0\n")
    with pytest.raises(ParamsError, match=r"unknown key 'vehicle\.mass_typo'"):
        load_params(_write(tmp_path, text))


def test_unknown_top_level_key_named(tmp_path):
    with pytest.raises(ParamsError, match=r"unknown key 'extra'"):
        load_params(_write(tmp_path, "extra = 1\n" + SEED_TEXT))


@pytest.mark.parametrize("value", ['"450"', "true", "[450.0]", "nan", "inf"])
def test_non_numeric_named(tmp_path, value):
    with pytest.raises(ParamsError, match=r"'vehicle\.ms' must be (a number|finite)"):
        load_params(_write(tmp_path, _replace_line("ms", f"ms = {value}")))


@pytest.mark.parametrize("key", ["ms", "kt", "beta", "V", "Ap", "stroke", "v_max"])
@pytest.mark.parametrize("value", ["0.0", "-1.0"])
def test_non_positive_named(tmp_path, key, value):
    with pytest.raises(ParamsError, match=rf"'\w+\.{key}' must be > 0"):
        load_params(_write(tmp_path, _replace_line(key, f"{key} = {value}")))


def test_negative_noise_refused_but_negative_bias_allowed(tmp_path):
    with pytest.raises(ParamsError, match=r"'sensors\.noise_body_vel' must be >= 0"):
        load_params(_write(tmp_path, _replace_line("noise_body_vel", "noise_body_vel = -1e-3")))
    p = load_params(_write(tmp_path, _replace_line("bias_force", "bias_force = -3.0")))
    assert p.sensors.bias_force == -3.0


@pytest.mark.parametrize("key, value, msg", [
    ("P0", "220.0e5", r"'actuator\.P0' must be < actuator\.Ps"),
    ("p_relief", "210.0e5", r"'actuator\.p_relief' must be < actuator\.Ps"),
])
def test_cross_key_limits(tmp_path, key, value, msg):
    with pytest.raises(ParamsError, match=msg):
        load_params(_write(tmp_path, _replace_line(key, f"{key} = {value}")))


def test_missing_table_and_bad_toml_and_missing_file(tmp_path):
    no_sensors = SEED_TEXT.split("[sensors]")[0]
    with pytest.raises(ParamsError, match=r"missing table '\[sensors\]'"):
        load_params(_write(tmp_path, no_sensors))
    with pytest.raises(ParamsError, match="not valid TOML"):
        load_params(_write(tmp_path, SEED_TEXT + "\nbroken = = 1\n"))
    with pytest.raises(ParamsError, match=r"no parameter set 'no_such_set'; valid: authority, low_leak, seed"):
        load_params("no_such_set")
    with pytest.raises(ParamsError, match="no such parameter file"):
        load_params(tmp_path / "none.toml")
    with pytest.raises(ParamsError, match=r"missing key 'name'"):
        load_params(_write(tmp_path, _replace_line("name", None)))


@pytest.mark.parametrize("key", ["flow_coefficient", "open_time", "close_time"])
def test_bypass_keys_required_and_positive(tmp_path, key):
    with pytest.raises(ParamsError, match=rf"missing key 'bypass\.{key}'"):
        load_params(_write(tmp_path, _replace_line(key, None)))
    with pytest.raises(ParamsError, match=rf"'bypass\.{key}' must be > 0"):
        load_params(_write(tmp_path, _replace_line(key, f"{key} = 0.0")))


def test_bypass_table_required(tmp_path):
    text = SEED_TEXT.split("[bypass]")[0]
    with pytest.raises(ParamsError, match=r"missing table '\[bypass\]'"):
        load_params(_write(tmp_path, text))


@pytest.mark.parametrize("line, key", [
    ('name = "seed\\"\\n#error injected"', "name"),   # a quote and a newline: would reach ctl_config.h
    ('name = "9lives"', "name"),
    ('name = "a b"', "name"),
    ('description = "ends a comment */ here"', "description"),
    ('description = "two\\nlines"', "description"),
])
def test_strings_that_reach_generated_c_are_refused(tmp_path, line, key):
    with pytest.raises(ParamsError, match=rf"key '{key}' must be"):
        load_params(_write(tmp_path, _replace_line(key, line)))
