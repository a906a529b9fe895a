"""Materials of the benchmark tests, read from validation_data (source in the metadata)."""
import refdem
from refdem.validation_data import load_table


def material_from_row(row) -> refdem.Material:
    return refdem.Material(str(row["material"]), density=float(row["density_kg_m3"]),
                           youngs_modulus=float(row["youngs_modulus_Pa"]),
                           poisson_ratio=float(row["poisson_ratio"]))


def rows(name):
    return [r for _, r in load_table(name).data.iterrows()]
