"""solve stage of the tetcontact pipeline."""
