"""Reports: the paper's figures and Table 3, and the analyses the paper lacks.

Imported only by the CLI and the study scripts (it needs matplotlib); FMUs
never bundle it.
"""
