"""Checks that every `units` attribute in dem's HDF5 files parses in pint, and
that every `unit` attribute of an H5MD file does once written in pint's notation.

    python3 examples/units_check.py run.h5 domain.h5 campaign.h5 run.h5md
"""

import re
import sys

import h5py
import pint


def h5md_to_pint(u):
    # H5MD writes "kg m-3": a space between factors, the exponent after the symbol.
    return " * ".join(re.sub(r"^([A-Za-z]+)(-?\d+)$", r"\1**\2", t) for t in u.split())


def main(paths):
    ureg = pint.UnitRegistry()
    for path in paths:
        seen = []

        def visit(name, obj):
            for key, parse in (("units", str), ("unit", h5md_to_pint)):
                if key in obj.attrs:
                    text = obj.attrs[key]
                    try:
                        ureg.parse_units(parse(text))
                    except Exception as e:  # pint raises several kinds
                        sys.exit(f"{path}:/{name}: {key} = {text!r} does not parse in pint: {e}")
                    seen.append(text)

        with h5py.File(path, "r") as f:
            visit("", f)
            f.visititems(visit)
        if not seen:
            sys.exit(f"{path}: no units attribute at all")
        print(f"{path}: {len(seen)} units attributes parse in pint ({', '.join(sorted(set(seen)))})")


if __name__ == "__main__":
    main(sys.argv[1:])
