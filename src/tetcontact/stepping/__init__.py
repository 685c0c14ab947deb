"""stepping stage of the tetcontact pipeline."""
