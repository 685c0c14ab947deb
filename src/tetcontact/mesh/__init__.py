"""mesh stage of the tetcontact pipeline."""
