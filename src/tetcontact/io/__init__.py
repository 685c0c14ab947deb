"""io stage of the tetcontact pipeline."""
