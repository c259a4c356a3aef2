# Held-out set: written after the lexicon (agent/planners/lexicon.py) was frozen,
# mostly with verbs it does not know, to measure what the LLM adds. Same format
# as cases.yaml. Not used for tuning.
kitchen:
  - ["Splash the contents of the red cup into the bowl", "pour red_cup bowl"]
  - ["Serve the water from the bottle into the blue cup", "pour bottle blue_cup"]
  - ["Pop the red cup onto the plate", "place red_cup plate"]
  - ["Plonk the bottle in the bowl", "place bottle bowl"]
  - ["Invert the red cup over the bowl", "pour red_cup bowl"]
  - ["Shift the bowl to the right", "push bowl direction=right"]
  - ["Scoop up the red cup", "pickup red_cup"]
  - ["Pinch the red cup and then invert it over the bowl", "grasp red_cup; pour red_cup bowl"]
  - ["Upend the bottle into the blue cup", "pour bottle blue_cup"]
  - ["Trickle the blue cup into the red cup", "pour blue_cup red_cup"]
cutting:
  - ["Bring the knife down on the apple", "cut knife apple"]
  - ["Quarter the orange", "cut knife orange"]
  - ["Saw through the banana with the knife", "cut knife banana"]
  - ["Nestle the apple in the bowl", "place apple bowl"]
  - ["Tuck the banana into the bowl", "place banana bowl"]
  - ["Snag the knife", "grasp knife"]
  - ["Wield the knife and quarter the apple", "grasp knife; cut knife apple"]
appliances:
  - ["Crack the oven open", "open oven"]
  - ["Flick the switch", "press button"]
  - ["Mash the button", "press button"]
  - ["Ease the drawer out", "pull drawer"]
  - ["Seal the cabinet", "close cabinet"]
  - ["Knock the block to the left", "push block direction=left"]
  - ["Pinch the cup", "grasp cup"]
  - ["Unclose the cabinet", "open cabinet"]
hanging:
  - ["Loop the red mug onto the hook", "hang_on red_mug hook"]
  - ["Mount the white mug on the peg", "hang_on white_mug hook"]
  - ["Stow the red mug in the basket", "place red_mug basket"]
  - ["Dangle the white mug from the hook", "hang_on white_mug hook"]
blocks:
  - ["Perch the red block on the blue block", "place red_block blue_block"]
  - ["Balance the green block on the red block", "place green_block red_block"]
  - ["Budge the blue block to the right", "push blue_block direction=right"]
  - ["Nab the red block", "grasp red_block"]
  - ["Jab the button", "press button"]
  - ["Tow the drawer", "pull drawer"]
  - ["Hurl the red block", "REFUSE"]
