"""Design studies (thesis Ch. V): the trials and searches (``trials``), running them on local
processes or a Dask cluster (``runner``), and their tables and plots (``report``)."""
