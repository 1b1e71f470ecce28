"""Case-file text without the optional actuator rate limits (the flap and throttle rates)."""

RATE_FIELDS = ("flap_rate_deg_s", "throttle_rate_per_s")


def without_rate_fields(text: str) -> str:
    """``text`` (a case file) with every line setting one of RATE_FIELDS removed."""
    return "\n".join(line for line in text.splitlines() if line.split("=")[0].strip() not in RATE_FIELDS) + "\n"
