"""Write the seed's published parameter sets as mechanism files, from ``ciszkiewicz2014_parameters.csv``.

Run from the project root::

    python data/ciszkiewicz2014_make.py
    kneeopt sweep data/ciszkiewicz2014_estimated20.urdf --driver flexion --start 0 --stop 80 --step 10 --out out/ref20
    cp out/ref20/sweep.csv data/ciszkiewicz2014_reference20.csv

The sweep is the reference motion of ``problems/ciszkiewicz2014_estimate20.toml`` and
``..._estimate18.toml``.
"""

from pathlib import Path

from kneeopt.kinds.estimation import read_parameter_table
from kneeopt.model import load_mechanism, save_mechanism

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    base = load_mechanism(HERE.parent / "urdf" / "ciszkiewicz2014_spherical.urdf")
    for column in ("estimated20_mm", "estimated18_mm"):
        values = read_parameter_table(HERE / "ciszkiewicz2014_parameters.csv", column)
        mech = base.with_parameters(values, display=True)
        out = HERE / f"ciszkiewicz2014_{column[:-3]}.urdf"
        save_mechanism(mech, out)
        print(out)
