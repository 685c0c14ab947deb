"""fem stage of the tetcontact pipeline."""
