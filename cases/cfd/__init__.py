"""OpenFOAM dictionary templates (``templates/``) and shipped CFD results of the pitching study."""
from pathlib import Path

CFD_DIR = Path(__file__).resolve().parent
#: The dictionaries ``identification.openfoam.write_case`` fills in (``@name@`` placeholders).
TEMPLATE_DIR = CFD_DIR / "templates"
