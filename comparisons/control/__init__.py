"""Model-based tracking control on the Pinocchio plant."""
