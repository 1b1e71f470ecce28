"""pytest from a checkout tests the checkout: gkflight.* maps onto these folders (see _checkout)."""
import _checkout  # noqa: F401
