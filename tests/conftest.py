"""Test-suite settings: OCPs are evaluated in CasADi's virtual machine unless a test asks for compiled code
(``compiled=True``), so the suite does not compile every problem it builds; child processes inherit this."""
import os

os.environ.setdefault("SENSORPLAN_COMPILED", "0")
