"""pythonfmu slave classes of the planetfmu FMUs (thin adapters over planetfmu).

Each file is the script of one FMU; ``planetfmu build-fmus`` bundles it with a
private copy of the planetfmu library (see :mod:`planetfmu.fmi.build`).
"""
