"""uasfault: placeholder init during bootstrap."""
