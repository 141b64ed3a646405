"""Plant parameters, TOML, CLI overrides and the PX4 parameter table."""

from __future__ import annotations

import argparse
import struct

import pytest

from sitl_stub.__main__ import build_parser, config_from_args
from sitl_stub.params import ConfigError, VehicleParams, add_vehicle_arguments, apply_vehicle_arguments
from sitl_stub.px4params import PARAM_TYPE_INT32, ParamTable, decode_wire_value, default_params


def test_defaults_are_the_seed_vehicle_with_exact_hover_thrust():
    p = VehicleParams()
    assert (p.mass_kg, p.inertia_kgm2, p.arm_length_m, p.max_thrust_n) == (2.0, (5.1e-3, 5.1e-3, 10.2e-3), 0.2, 39.2)
    assert p.gravity_m_s2 == 9.80665 and p.max_torque_nm == (0.5, 0.5, 0.1)
    assert p.hover_thrust == 2.0 * 9.80665 / 39.2 == pytest.approx(0.5003392857142857, rel=1e-15)
    assert VehicleParams(payload_kg=0.5).hover_thrust == pytest.approx(2.5 * 9.80665 / 39.2)


@pytest.mark.parametrize("bad", [{"mass_kg": 0}, {"inertia_kgm2": (1, 2)}, {"max_torque_nm": (0.5, -1, 0.1)},
                                 {"motor_tau_s": -0.1}, {"noise_pos_m": float("nan")}])
def test_invalid_values_are_config_errors(bad):
    with pytest.raises(ConfigError):
        VehicleParams(**bad)


def test_toml_vehicle_table_or_top_level_and_unknown_keys(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text('[vehicle]\nmass_kg = 1.5\ninertia_kgm2 = [1e-3, 2e-3, 3e-3]\nnoise = 2.0\n')
    p = VehicleParams.from_toml(f)
    assert p.mass_kg == 1.5 and p.inertia_kgm2 == (1e-3, 2e-3, 3e-3) and p.noise_pos_m == pytest.approx(0.02)
    f.write_text("payload_kg = 0.25\n")
    assert VehicleParams.from_toml(f).payload_kg == 0.25
    f.write_text("mass = 3\n")
    with pytest.raises(ConfigError, match="mass"):
        VehicleParams.from_toml(f)
    f.write_text("mass_kg = [\n")
    with pytest.raises(ConfigError, match="cannot read"):
        VehicleParams.from_toml(f)


def test_every_field_has_a_flag_and_flags_override():
    parser = argparse.ArgumentParser()
    add_vehicle_arguments(parser)
    args = parser.parse_args(["--mass-kg", "3", "--inertia-kgm2", "1,2,3", "--noise", "1",
                              "--noise-att-rad", "0.5", "--wind-ned-m-s", "1,0,0"])
    p = apply_vehicle_arguments(VehicleParams(payload_kg=0.1), args)
    assert p.mass_kg == 3 and p.inertia_kgm2 == (1, 2, 3) and p.payload_kg == 0.1
    assert p.noise_pos_m == 0.01 and p.noise_att_rad == 0.5 and p.wind_ned_m_s == (1, 0, 0)
    dests = {a.dest for a in parser._actions}
    assert set(VehicleParams.__dataclass_fields__) <= dests


def test_cli_precedence_flags_over_toml(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('mass_kg = 2.2\n[server]\nspeed = 3.0\nseed = 4\nbind = "127.0.0.1:0"\n[params]\nCOM_OF_LOSS_T = 0.7\n')
    cfg = config_from_args(build_parser().parse_args(["--config", str(f), "--speed", "5", "--param", "MPC_Z_P=2"]))
    assert cfg.params.mass_kg == 2.2 and cfg.speed == 5.0 and cfg.seed == 4 and cfg.bind == ("127.0.0.1", 0)
    assert cfg.param_overrides == {"COM_OF_LOSS_T": 0.7, "MPC_Z_P": 2.0}
    f.write_text("[server]\nwhat = 1\n")
    with pytest.raises(ConfigError, match="what"):
        config_from_args(build_parser().parse_args(["--config", str(f)]))


def test_param_table_types_read_only_and_overrides():
    t = ParamTable(default_params(VehicleParams()), {"COM_OF_LOSS_T": 0.5})
    assert t["COM_OF_LOSS_T"] == 0.5 and t["MIS_TAKEOFF_ALT"] == 2.5 and t.version == 1
    sys_id = t.get("MAV_SYS_ID")
    assert sys_id.type == PARAM_TYPE_INT32 and struct.pack("<f", sys_id.wire_value()) == struct.pack("<i", 1)
    assert decode_wire_value(sys_id.wire_value(), PARAM_TYPE_INT32) == 1.0
    assert t.set("SIM_MASS", 5.0) is None and t["SIM_MASS"] == 2.0  # plant reports are read-only
    assert t.set("MPC_THR_HOVER", 0.4).value == pytest.approx(0.4) and t.version == 2
    assert t.set("NOPE", 1.0) is None and t.at(len(t)) is None and t.index("MPC_THR_HOVER") is not None
    with pytest.raises(ConfigError):
        ParamTable(default_params(VehicleParams()), {"NOPE": 1.0})
    assert all(len(p.name) <= 16 for p in t)
