# The questionnaire (/survey) and why an answer is refused (the page and the
# JSON API). Every message here is shipped in every language.

survey-heading = About your experience
survey-lead-source = Sophie's log is complete. Please rate each statement from 1 (strongly disagree) to 7 (strongly agree). Every statement needs an answer.
survey-lead = { $pages ->
    [one] Sophie's log is complete. Please answer every question; only those marked "optional" may be left empty.
   *[other] Sophie's log is complete. Please answer every question on the { $pages } pages below, then send them all at the end; only those marked "optional" may be left empty.
}
survey-page = Page { $page } of { $pages }
survey-page-titled = Page { $page } of { $pages }: { $title }
survey-optional = (optional)
survey-range = ({ $min } to { $max })
survey-send = Send my answers
survey-hint-scale = Please choose an answer for this statement.
survey-hint-multiple = Please choose at least one.
survey-hint-choice = Please choose one answer.
survey-hint-number = Please give a number from { $min } to { $max }.
survey-hint-whole-number = Please give a whole number from { $min } to { $max }.
survey-hint-text = Please check this answer: at most { $max } characters.
survey-hint-required-text = Please check this answer: at most { $max } characters, and not empty.
survey-comment-too-long = the comment is longer than { $max } characters
survey-please-answer = please answer { $items }
survey-no-such-item = the questionnaire has no item { $items }
survey-not-the-source = this study has a questionnaire of its own: send its answers by item id, as `items`
survey-malformed = item `{ $item }`: give a number, a text, or a list of options
survey-why-missing = please answer it
survey-why-one-only = give one answer only
survey-why-scale = choose a whole number from 1 to { $points }
survey-why-choice = choose one of the options
survey-why-not-an-option = `{ $value }` is not one of the options
survey-why-too-long = at most { $max } characters
survey-why-number = give a number from { $min } to { $max }
survey-why-whole-number = give a whole number from { $min } to { $max }

## The source's 18 statements, for a study file without its own
## (`survey-statement-<topic>`; English is the study's wording, config::default_survey).

survey-statement-enjoyment = I enjoyed teaching Sophie.
survey-statement-play_again = I would like to teach Sophie again.
survey-statement-interface_clarity = The screen and its controls were easy to understand.
survey-statement-interface_responsiveness = The game reacted promptly to what I did.
survey-statement-character_responsiveness = Sophie responded to my feedback.
survey-statement-understood_intentions = I could tell what Sophie was about to do.
survey-statement-improvement = Sophie got better at the task over time.
survey-statement-useless_actions = Sophie spent a lot of her time on pointless actions.
survey-statement-understood_doing = I understood what Sophie was doing.
survey-statement-understood_goals = I understood what Sophie was trying to achieve.
survey-statement-understood_errors = I understood why Sophie made her mistakes.
survey-statement-told_undecided = I could tell when Sophie was unsure what to do next.
survey-statement-teacher_effect = My teaching made a positive difference to how Sophie learned.
survey-statement-understood_direction = I could tell where Sophie's attention was directed.
survey-statement-investment_paid_off = The effort I put into teaching Sophie paid off.
survey-statement-reward_aboutness = When I gave feedback, I knew which of Sophie's actions it was about.
survey-statement-needed_less = Over time Sophie needed less help from me.
survey-statement-ml_experience = I have experience with machine learning.
survey-scale-disagree = strongly disagree
survey-scale-agree = strongly agree
survey-comment = Anything else you want to tell us (optional):
