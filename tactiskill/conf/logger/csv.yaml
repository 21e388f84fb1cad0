# CSV only: <run>/logs/csv/scalars/<name>.csv
backends: [csv]
project: tactiskill
offline: true
group: null
