"""The fixed numbers of traffic's command line, in a module that imports nothing heavy (the
``usdwear --help`` parser reads them without loading scipy, embree or the pipeline)."""

#: walkers per day of a route that authors no ``wear:story:<story>:walkersPerDay``
DEFAULT_WALKERS_PER_DAY = 100.0
#: days simulated (``--days``): a year
DEFAULT_DAYS = 365.0
#: contacts per square metre at which usage reaches 1 - 1/e (0.63): about a year of a few
#: hundred people a day on one walking lane (a lane takes ~4 contacts/m^2 per walker on the
#: flat and ~10 on stairs); usage 0.5 at 0.69 x, 0.9 at 2.3 x this
CONTACTS_SCALE = 250_000.0
