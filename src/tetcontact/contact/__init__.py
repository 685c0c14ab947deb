"""contact stage of the tetcontact pipeline."""
