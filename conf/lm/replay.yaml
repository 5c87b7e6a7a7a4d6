# Answers from an earlier run's transcripts, without any model:
#   lm=replay lm.path=outputs/<date>/<time>/transcripts.jsonl   (a run directory works too)
# Requests are matched by messages + per-call settings (as the caller asked them, whichever provider form
# was sent); an unrecorded request is an error.
name: replay
backend: replay
model: replay                # replaced by replay/<recorded model>
api_base: null
path: ???                    # mandatory
structured: json_schema      # the recorded answers need no schema; prompt_only would change the requests
repair: 0                    # set to the recorded run's lm.repair to replay its re-asks
temperature_range: [0.0, 2.0]
cache: false                 # every call is answered from the recording
num_retries: 0
retry_timeouts: false
breaker: 5                   # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
