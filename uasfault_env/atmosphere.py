"""International Standard Atmosphere, troposphere (0-11 km): compiled and NumPy-callable.

Source: ISO 2533:1975 / ICAO Doc 7488 sea-level values and lapse rate.
"""

from __future__ import annotations

from numba import njit

SEA_LEVEL_TEMPERATURE = 288.15  #: K
SEA_LEVEL_PRESSURE = 101325.0  #: Pa
LAPSE_RATE = 0.0065  #: K/m
GAS_CONSTANT = 287.05287  #: J/(kg K), dry air
_EXPONENT = 9.80665 / (GAS_CONSTANT * LAPSE_RATE)  # g / (R L) = 5.2559


@njit(cache=True)
def isa(altitude: float) -> tuple[float, float, float]:
    """Return (temperature K, pressure Pa, density kg/m^3) at a geometric altitude (m).

    Altitude is clamped to the troposphere model's range [-500 m, 11000 m].
    """
    h = min(max(altitude, -500.0), 11000.0)
    temperature = SEA_LEVEL_TEMPERATURE - LAPSE_RATE * h
    pressure = SEA_LEVEL_PRESSURE * (temperature / SEA_LEVEL_TEMPERATURE) ** _EXPONENT
    return temperature, pressure, pressure / (GAS_CONSTANT * temperature)
