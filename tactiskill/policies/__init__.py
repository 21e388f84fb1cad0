"""Policies: frozen bases, the residual actor, the critic, the action composition (contact gate,
residual low-pass) and building them from a config."""
