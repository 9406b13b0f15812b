# The tutorial: coal on a network that is not the paper's grid (two sources, a
# side branch), executed like the other notebooks and part of the default target.

CUSTOM_NETWORK_FILE = "config/networks/two_sources.yaml"
CUSTOM_NETWORK = {
    "json": "results/custom_network.json",
    "states_png": "figures/custom_network_states.png",
    "states_pdf": "figures/custom_network_states.pdf",
    "coalitions_png": "figures/custom_network_coalitions.png",
    "coalitions_pdf": "figures/custom_network_coalitions.pdf",
    "html": "results/notebooks/custom_network.html",
}


use rule notebook as custom_network with:
    input:
        notebook="notebooks/custom_network.ipynb",
        runner=NOTEBOOK_RUNNER,
        network=CUSTOM_NETWORK_FILE,
        code=code("*.py"),
    output:
        **{
            **CUSTOM_NETWORK,
            # `make report`: the tutorial's figures and rendered notebook on the page
            **{
                key: report(
                    CUSTOM_NETWORK[key],
                    caption="../report/custom_network_figures.rst",
                    category="Tutorial",
                )
                for key in ("states_png", "coalitions_png")
            },
            "html": report(
                CUSTOM_NETWORK["html"],
                caption="../report/notebook_custom_network.rst",
                category="Rendered notebooks",
            ),
        },
    # the tutorial does not depend on the configuration: always the reference's paths
    log:
        notebook="results/notebooks/custom_network.ipynb",
        stderr="results/logs/custom_network.log",
    params:
        parameters=dict(
            network=CUSTOM_NETWORK_FILE,
            out_json=CUSTOM_NETWORK["json"],
            out_states_png=CUSTOM_NETWORK["states_png"],
            out_states_pdf=CUSTOM_NETWORK["states_pdf"],
            out_coalitions_png=CUSTOM_NETWORK["coalitions_png"],
            out_coalitions_pdf=CUSTOM_NETWORK["coalitions_pdf"],
        ),
