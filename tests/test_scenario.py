import math
import pickle

import pytest

from ris_uav_env import Scenario


def test_defaults_are_the_paper_section_iv():
    sc = Scenario()
    assert sc.q_0 == (-500.0, 20.0) and sc.q_F == (500.0, 20.0)
    assert sc.w_G == (0.0, 70.0) and sc.w_R == (0.0, 0.0)
    assert (sc.z_U, sc.z_R, sc.v_max, sc.delta_t, sc.T, sc.M) == (80.0, 40.0, 25.0, 1.0, 740.0, 90)
    assert sc.D == 25.0 and sc.N == 740
    assert math.isclose(sc.sigma2, 1e-11, rel_tol=1e-12)  # -80 dBm
    assert math.isclose(sc.gamma0, 1e9, rel_tol=1e-12)
    assert math.isclose(sc.rho, 0.01, rel_tol=1e-12)
    assert math.isclose(sc.beta, 10**0.3, rel_tol=1e-12)
    assert (sc.alpha, sc.kappa, sc.epsilon, sc.d_over_lambda) == (2.8, 3.5, 1e-4, 0.5)


def test_override_one_field_and_replace():
    sc = Scenario(T=100)
    assert sc.N == 100 and sc.M == 90
    assert sc.replace(T=60).N == 60
    assert Scenario(T=100) == Scenario(T=100.0)
    assert pickle.loads(pickle.dumps(sc)) == sc


def test_shortest_flight_is_allowed():
    assert Scenario(T=40).N == 40


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"T": 30}, "T = 30 s: flying 1000 m at v_max = 25 m/s needs at least 40 s"),
        ({"T": 39}, "needs at least 40 s"),
        ({"T": 100.5}, "T = 100.5 s: T / delta_t = 100.5 is not a whole number of slots"),
        ({"M": 0}, "M = 0"),
        ({"M": 2.5}, "M = 2.5"),
        ({"v_max": 0}, "v_max = 0.0: must be positive"),
        ({"v_max": -3}, "v_max = -3.0: must be positive"),
        ({"delta_t": 0}, "delta_t = 0.0: must be positive"),
        ({"z_U": -1}, "z_U = -1.0: must be positive"),
        ({"z_R": 0}, "z_R = 0.0: must be positive"),
        ({"z_R": 90}, "z_R = 90 m: the RIS must sit below the UAV altitude"),
        ({"P": 0}, "P = 0.0: must be positive"),
        ({"kappa": -2}, "kappa = -2.0: must be positive"),
        ({"alpha": math.nan}, "alpha = nan: must be finite"),
        ({"rho_dB": math.inf}, "rho_dB = inf: must be finite"),
        ({"epsilon": 0}, "epsilon = 0.0: must be positive"),
        ({"d_over_lambda": 0}, "d_over_lambda = 0.0: must be positive"),
        ({"q_0": (1.0, math.nan)}, "q_0 = "),
        ({"w_G": (1.0, 2.0, 3.0)}, "w_G = "),
        ({"T": "long"}, "T = 'long': expected a real number"),
    ],
)
def test_invalid_values_raise_naming_the_parameter(kwargs, message):
    with pytest.raises(ValueError) as err:
        Scenario(**kwargs)
    assert message in str(err.value)


def test_replace_rejects_unknown_and_derived_fields():
    with pytest.raises(ValueError, match="unknown Scenario field"):
        Scenario().replace(speed=3)
    with pytest.raises(ValueError, match="unknown Scenario field"):
        Scenario().replace(N=3)
