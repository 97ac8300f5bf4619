flight: ../../../configs/a09_209_1.yaml
spn_s: [100, 110]
attitude: {model: coning}
